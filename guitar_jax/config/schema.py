"""The run's config as a schema: frozen dataclasses whose field metadata is the `--set` help.

Standard library only, so that every layer of the package may import it. Each section checks its
own values (`validate`, or `__post_init__` where a value must be made hashable); a component
checks what only it can know (sizes against its env) when it is built.
"""

import dataclasses
import json
import math
import operator

ALGOS = ("guitar", "filter", "mm", "bc", "bc_mix")
RESETS = ("start", "expert", "offline", "mix")
AUTO_RESETS = ("auto", "chunks", "pool")
SOLVERS = ("sac", "ppo", "td3bc")
ROLLIN_ACTIONS = ("sample", "mode")  # how a BC roll-in acts (resets.Rollin)
FEATURE_VIEWS = ("full", "state")
ACTIVATIONS = ("relu", "swish", "tanh")
LR_SCHEDULES = ("linear", "constant")


class ConfigError(ValueError):
    """A config value, key, preset or algorithm name is invalid; the message names the fix."""


BC_METHODS = ("likelihood", "td3bc")


def field(default, help: str):
    """A dataclass field with its `--set` help line."""
    return dataclasses.field(default=default, metadata={"help": help})


def one_of(name: str, value, allowed) -> None:
    if value not in allowed:
        raise ConfigError(f"{name} '{value}' is unknown; valid values: {', '.join(allowed)}")


def _hidden(value, name: str = "hidden", allow_empty: bool = True) -> tuple[int, ...]:
    try:
        hidden = tuple(int(h) for h in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a sequence of positive ints, got {value!r}") from None
    if any(h <= 0 for h in hidden) or not (hidden or allow_empty):
        raise ValueError(f"{name} must hold {'' if allow_empty else 'at least one '}positive widths, got {hidden}")
    return hidden


@dataclasses.dataclass(frozen=True)
class SACConfig:
    """SAC hyperparameters; defaults are the paper's MuJoCo values (REFERENCE.md, Table 1)."""

    buffer_size: int = field(1_000_000, "replay capacity in transitions (per seed)")
    batch_size: int = field(256, "minibatch size of one gradient step")
    gamma: float = field(0.98, "discount factor")
    tau: float = field(0.02, "Polyak coefficient of the target critics, applied every gradient step")
    train_freq: int = field(64, "batched env steps per call of step (each steps all envs)")
    grad_steps: int = field(64, "gradient steps per call of step")
    learning_rate: float = field(7.3e-4, "initial learning rate of actor, critics and temperature")
    lr_schedule: str = field("linear", "linear (to 0 over total_env_steps, as the paper) | constant")
    total_env_steps: int = field(1_000_000, "horizon of the linear lr schedule, in env transitions")
    optimistic: bool = field(True, "optimistic Adam for actor and critics (the paper); alpha uses Adam")
    hidden: tuple[int, ...] = field((256, 256), "hidden widths of the policy and of each critic")
    n_critics: int = field(2, "size of the clipped double-Q ensemble")
    learning_starts: int = field(10_000, "env transitions of uniform random actions before any update")
    init_alpha: float = field(1.0, "initial entropy temperature (SB3 auto_1.0)")
    target_entropy: float | None = field(None, "entropy target; none: -action size (SB3 auto)")
    reward_scale: float = field(1.0, "multiplies every (relabelled) reward")
    normalize_observations: bool = field(True, "running observation statistics in the policy's normaliser")
    max_grad_norm: float | None = field(None, "global-norm clipping of every gradient; none: no clipping")
    gsde: bool = field(False, "state-dependent exploration (paper Table 1; SB3 use_sde)")
    gsde_log_std_init: float = field(-3.0, "initial log-std of the gSDE noise matrix (SB3's SAC default)")
    actor_uses_updated_critic: bool = field(
        False, "the actor loss reads the critics after this gradient step's critic update (SB3) or before (Brax)")

    def validate(self) -> None:
        positive = ("buffer_size", "batch_size", "train_freq", "grad_steps", "total_env_steps", "n_critics")
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f"SACConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"SACConfig.gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"SACConfig.tau must be in (0, 1], got {self.tau}")
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ValueError(f"SACConfig.learning_rate must be > 0 and finite, got {self.learning_rate}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"SACConfig.lr_schedule must be 'linear' or 'constant', got {self.lr_schedule!r}")
        if self.learning_starts < 0:
            raise ValueError(f"SACConfig.learning_starts must be >= 0, got {self.learning_starts}")
        if self.init_alpha <= 0:
            raise ValueError(f"SACConfig.init_alpha must be > 0, got {self.init_alpha}")


@dataclasses.dataclass(frozen=True)
class TD3BCConfig:
    """TD3+BC hyperparameters; defaults are the public TD3+BC code's (module docstring)."""

    buffer_size: int = field(1_000_000, "replay capacity in transitions (per seed)")
    batch_size: int = field(256, "minibatch size of one gradient step")
    gamma: float = field(0.99, "discount factor")
    tau: float = field(0.005, "Polyak coefficient of the target actor and critics, at every actor step")
    train_freq: int = field(64, "batched env steps per `step` (each steps all B envs), as SACConfig")
    grad_steps: int = field(64, "critic gradient steps per `step`; a multiple of policy_delay")
    actor_lr: float = field(3e-4, "learning rate of the actor (constant)")
    critic_lr: float = field(3e-4, "learning rate of the critics (constant)")
    optimistic: bool = field(False, "optimistic Adam (the public IRL code) instead of Adam (TD3+BC)")
    hidden: tuple[int, ...] = field((256, 256), "hidden widths of the actor and each critic")
    policy_noise: float = field(0.2, "std of the target-policy smoothing noise")
    noise_clip: float = field(0.5, "the smoothing noise is clipped to [-noise_clip, noise_clip]")
    policy_delay: int = field(2, "critic steps per actor step and target update")
    alpha: float | None = field(2.5, "lambda = alpha / mean|Q|; 0: no Q term (BC); None: lambda = 1 (TD3)")
    bc_weight: float = field(1.0, "weight of mean (pi(s) - a)^2 in the actor loss; 0: no BC term")
    exploration_noise: float = field(0.1, "std of the Gaussian noise on the collector's actions")
    learning_starts: int = field(25_000, "env transitions of uniform random actions before any update (TD3)")
    reward_scale: float = field(1.0, "multiplies every (relabelled) reward")
    normalize_observations: bool = field(True, "running mean/std of trained-on states, in PolicyParams.normalizer")

    def __post_init__(self):
        try:
            hidden = tuple(int(h) for h in self.hidden)
        except (TypeError, ValueError):
            raise ValueError(f"TD3BCConfig.hidden must be a sequence of positive ints, got {self.hidden!r}") from None
        object.__setattr__(self, "hidden", hidden)

    def validate(self) -> None:
        for name in ("buffer_size", "batch_size", "train_freq", "grad_steps", "policy_delay"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ValueError(f"TD3BCConfig.{name} must be a positive int, got {value!r}")
        if not self.hidden or any(h <= 0 for h in self.hidden):
            raise ValueError(f"TD3BCConfig.hidden must hold at least one positive width, got {self.hidden}")
        if self.grad_steps % self.policy_delay:
            raise ValueError(
                f"TD3BCConfig.grad_steps={self.grad_steps} must be a multiple of policy_delay={self.policy_delay} "
                "(every call then ends on an actor step); round grad_steps to a multiple")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"TD3BCConfig.gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 < self.tau <= 1.0:
            raise ValueError(f"TD3BCConfig.tau must be in (0, 1], got {self.tau}")
        for name in ("actor_lr", "critic_lr"):
            value = getattr(self, name)
            if not (value > 0 and math.isfinite(value)):
                raise ValueError(f"TD3BCConfig.{name} must be > 0 and finite, got {value}")
        for name in ("policy_noise", "noise_clip", "exploration_noise", "bc_weight"):
            value = getattr(self, name)
            if not (value >= 0 and math.isfinite(value)):
                raise ValueError(f"TD3BCConfig.{name} must be >= 0 and finite, got {value}")
        if self.alpha is not None and not (self.alpha >= 0 and math.isfinite(self.alpha)):
            raise ValueError(f"TD3BCConfig.alpha must be >= 0 and finite, or None for TD3's lambda = 1, got {self.alpha}")
        if self.alpha == 0 and self.bc_weight == 0:
            raise ValueError("TD3BCConfig.alpha=0 and bc_weight=0 leave the actor no loss; "
                             "set alpha (Q term) or bc_weight (BC term) above 0")
        if self.learning_starts < 0:
            raise ValueError(f"TD3BCConfig.learning_starts must be >= 0, got {self.learning_starts}")



@dataclasses.dataclass(frozen=True)
class PPOConfig:
    """PPO hyperparameters; defaults are Brax's for Ant (with 4,096 envs)."""

    unroll_length: int = field(5, "env steps per unroll (the GAE horizon, bootstrapped at its end)")
    num_unrolls: int = field(16, "consecutive unrolls per call of step")
    num_minibatches: int = field(32, "minibatches per epoch; must divide the batch's unrolls")
    num_updates_per_batch: int = field(4, "epochs over each batch")
    gamma: float = field(0.97, "discount factor")
    gae_lambda: float = field(0.95, "GAE lambda")
    clip_epsilon: float = field(0.3, "PPO ratio clipping")
    entropy_cost: float = field(1e-2, "weight of the entropy bonus")
    vf_coef: float = field(0.5, "value loss = 0.5 * vf_coef * mean((V - return)^2), as Brax")
    learning_rate: float = field(3e-4, "Adam step size (one optimiser over policy and value)")
    lr_schedule: str = field("constant", "constant | linear (to 0 over total_env_steps)")
    total_env_steps: int = field(50_000_000, "horizon of the linear lr schedule, in env transitions")
    optimistic: bool = field(False, "optimistic Adam instead of Adam (Brax: Adam)")
    max_grad_norm: float | None = field(None, "global-norm gradient clipping; none: no clipping")
    reward_scale: float = field(10.0, "multiplies every (relabelled) reward")
    normalize_advantages: bool = field(True, "normalise the advantages of each minibatch")
    normalize_observations: bool = field(True, "running observation statistics in the policy's normaliser")
    policy_hidden: tuple[int, ...] = field((32, 32, 32, 32), "hidden widths of the policy (Brax's PPO)")
    value_hidden: tuple[int, ...] = field((256, 256, 256, 256, 256), "hidden widths of the value net (Brax's PPO)")
    activation: str = field("swish", "hidden activation of both networks: relu | swish | tanh (Brax: swish)")

    def validate(self) -> None:
        for name in ("unroll_length", "num_unrolls", "num_minibatches", "num_updates_per_batch", "total_env_steps"):
            if getattr(self, name) <= 0:
                raise ValueError(f"PPOConfig.{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"PPOConfig.gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 <= self.gae_lambda <= 1.0:
            raise ValueError(f"PPOConfig.gae_lambda must be in [0, 1], got {self.gae_lambda}")
        if self.clip_epsilon <= 0:
            raise ValueError(f"PPOConfig.clip_epsilon must be > 0, got {self.clip_epsilon}")
        if not (self.learning_rate > 0 and math.isfinite(self.learning_rate)):
            raise ValueError(f"PPOConfig.learning_rate must be > 0 and finite, got {self.learning_rate}")
        if self.lr_schedule not in LR_SCHEDULES:
            raise ValueError(f"PPOConfig.lr_schedule must be 'linear' or 'constant', got {self.lr_schedule!r}")
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"PPOConfig.activation must be one of {', '.join(ACTIVATIONS)}, got {self.activation!r}")


@dataclasses.dataclass(frozen=True)
class BCConfig:
    """Behaviour cloning: of a tanh-Gaussian policy by maximum likelihood (agents/bc.py), or as the
    paper's maze BC baseline, TD3+BC's optimizer with the Q term zeroed (agents/td3bc.py)."""

    method: str = field("likelihood", "likelihood: tanh-Gaussian NLL; td3bc: TD3+BC, Q term zeroed (paper's maze BC; "
                        "uses bc.steps only)")
    steps: int = field(300_000, "gradient steps (paper: 300k for the MuJoCo BC baselines, 500k TD3+BC steps on the mazes)")
    batch_size: int = field(256, "(s, a) pairs per gradient step, drawn uniformly with replacement")
    lr: float = field(3e-4, "Adam learning rate (constant)")
    hidden: tuple[int, ...] = field((256, 256), "hidden widths of the policy")
    optimistic: bool = field(False, "optimistic Adam instead of Adam")
    action_eps: float = field(1e-5, "data actions are clipped to [-1 + eps, 1 - eps] before atanh")
    normalize_obs: bool = field(True, "fit the observation normaliser to the dataset (else identity)")
    obs_std_floor: float = field(1e-3, "coordinates of a smaller dataset std are centred, not scaled")
    log_every: int = field(10_000, "steps per compiled chunk, each logged as the mean of its metrics")

    def __post_init__(self):
        object.__setattr__(self, "hidden", _hidden(self.hidden, allow_empty=False))
        if self.method not in BC_METHODS:
            raise ValueError(f"method '{self.method}' is unknown; valid values: {', '.join(BC_METHODS)}")
        for name in ("steps", "batch_size", "log_every"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value > 0):
                raise ValueError(f"{name} must be a positive int, got {value!r}")
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be > 0 and finite, got {self.lr!r}")
        if not 0 < self.action_eps < 1:
            raise ValueError(f"action_eps must be in (0, 1), got {self.action_eps}")
        if not self.obs_std_floor >= 0:
            raise ValueError(f"obs_std_floor must be >= 0, got {self.obs_std_floor}")


@dataclasses.dataclass(frozen=True)
class DiscriminatorConfig:
    """The discriminator f(s, a) and its no-regret update, one optimistic-Adam step per outer
    iteration (hashable: a static argument)."""

    hidden: tuple[int, ...] = field((256, 256), "hidden widths of the ReLU MLP f; [] gives a linear f")
    lr: float = field(8e-4, "initial learning rate of f (paper: 8e-4 MuJoCo, 8e-3 antmaze), decayed linearly")
    lr_final_fraction: float = field(0.0, "end of the linear lr decay over the outer iterations, a fraction of lr")
    gp_coef: float = field(10.0, "weight of the gradient penalty")
    gp_target: float = field(0.4, "target norm of grad f at the expert-learner interpolates")
    batch_size: int = field(4096, "(s, a) pairs per side (expert, learner) in one update")
    features: str | tuple[int, ...] = field("full", "what f sees: full (obs, action) | state (obs) | [obs indices]")

    def __post_init__(self):
        object.__setattr__(self, "hidden", _hidden(self.hidden))
        if not (self.lr > 0 and math.isfinite(self.lr)):
            raise ValueError(f"lr must be > 0 and finite, got {self.lr!r}")
        if not 0.0 <= self.lr_final_fraction <= 1.0:
            raise ValueError(f"lr_final_fraction must be in [0, 1], got {self.lr_final_fraction}")
        if not self.gp_coef >= 0:
            raise ValueError(f"gp_coef must be >= 0, got {self.gp_coef}")
        if not self.gp_target >= 0:
            raise ValueError(f"gp_target must be >= 0, got {self.gp_target}")
        if not (isinstance(self.batch_size, int) and self.batch_size > 0):
            raise ValueError(f"batch_size must be a positive int, got {self.batch_size!r}")
        features = self.features
        views = f"features must be one of {FEATURE_VIEWS} or a tuple of obs indices, got {features!r}"
        if isinstance(features, str):
            if features not in FEATURE_VIEWS:
                raise ValueError(views)
            return
        try:
            idx = tuple(features)
        except TypeError:
            raise ValueError(views) from None
        if not idx or not all(hasattr(i, "__index__") and not isinstance(i, bool) for i in idx):
            raise ValueError(f"features as indices must be a non-empty tuple of ints, got {features!r}")
        idx = tuple(operator.index(i) for i in idx)
        if any(i < 0 for i in idx) or len(set(idx)) != len(idx):
            raise ValueError(f"features indices must be distinct and >= 0, got {idx}")
        object.__setattr__(self, "features", idx)


SIZES = ("seeds", "total_env_steps", "num_envs", "disc_every", "learner_trajectories", "eval_every",
         "eval_episodes", "reference_episodes", "rollin_states", "checkpoint_every")


@dataclasses.dataclass(frozen=True)
class Config:
    """Everything one run needs; each field's metadata is the help of its `--set` key."""

    env: str = field("humanoid_long_thigh", "learner env (a registered variant)")
    algo: str = field("guitar", "guitar | filter | mm | bc | bc_mix")
    preset: str = field("cpu", "cpu | gpu | paper")
    solver: str = field("sac", "policy solver of the IRL loop: sac | ppo | td3bc")
    seed: int = field(0, "first seed; seeds run vmapped in one process")
    seeds: int = field(1, "number of seeds")
    total_env_steps: int = field(1_000_000, "actor env steps of the solver, per seed")
    num_envs: int = field(16, "parallel envs of the solver")
    reset: str = field("start", "solver reset distribution: start | expert | offline | mix")
    reset_mode: str = field("state", "state (set qpos/qvel) | bc_rollin (roll a BC policy in; no generative model)")
    auto_reset: str = field("auto", "how the solver's envs reset: chunks (CPU, several seeds) | pool (GPU) | auto")
    alpha: float = field(0.5, "probability that a reset draws from the reset distribution instead of the start")
    expert_data: str = field("", "dataset setting of the expert (s, a) (python -m guitar_jax.data settings)")
    offline_data: str = field("", "dataset setting of offline (s, a) from a realizable policy")
    expert_policy: str = field("", "shipped policy of the expert reference line")
    realizable_policy: str = field("", "shipped policy of pi* on the learner env (reference line)")
    disc_every: int = field(10_000, "solver env steps between discriminator updates")
    learner_trajectories: int = field(4, "learner episodes from the start distribution per discriminator update")
    learner_source: str = field(
        "episodes", "learner samples of the discriminator: episodes (separate) | rollout (the PPO batch's learner_envs, "
        "start-only envs)")
    learner_terminations: bool = field(True, "the task's terminations end the learner's episodes (false: fixed horizon)")
    reward_shift: str = field("none", "learner reward offset: none (r = -f) | learner_max (r = c - f >= 0: a fall never pays)")
    eval_every: int = field(50_000, "solver env steps between evaluations")
    eval_episodes: int = field(10, "episodes per evaluation")
    reference_episodes: int = field(32, "episodes per policy of the one-off reference returns (random, expert, pi*, BC)")
    # 64: at least the buffer resets of one cpu-preset iteration (alpha 0.5, disc_every 50k, H 1000:
    # >= 25), so most of them are distinct roll-ins; a draw costs 64 x (H - 1) BC env steps
    # (benchmarks/rollin_refresh.py).
    rollin_states: int = field(64, "BC roll-in pool slots, redrawn every outer iteration (reset_mode=bc_rollin)")
    rollin_actions: str = field("sample", "the BC roll-in's actions: sample (stochastic) | mode (deterministic tanh(mean))")
    checkpoint_every: int = field(1, "evaluations between checkpoints")
    disc: DiscriminatorConfig = field(DiscriminatorConfig(), "the discriminator")
    sac: SACConfig = field(SACConfig(), "the SAC solver")
    ppo: PPOConfig = field(PPOConfig(), "the PPO solver")
    td3bc: TD3BCConfig = field(TD3BCConfig(), "the TD3+BC solver (the paper's maze optimiser)")
    bc: BCConfig = field(BCConfig(), "behaviour cloning (baselines and BC roll-ins)")

    def validate(self) -> "Config":
        """Self, with every value checked (the env name is checked where the config is loaded)."""
        one_of("algo", self.algo, ALGOS)
        one_of("solver", self.solver, SOLVERS)
        one_of("reset", self.reset, RESETS)
        one_of("reset_mode", self.reset_mode, ("state", "bc_rollin"))
        one_of("rollin_actions", self.rollin_actions, ROLLIN_ACTIONS)
        one_of("auto_reset", self.auto_reset, AUTO_RESETS)
        one_of("learner_source", self.learner_source, ("episodes", "rollout"))
        one_of("reward_shift", self.reward_shift, ("none", "learner_max"))
        if self.learner_source == "rollout" and self.solver != "ppo":
            raise ConfigError("learner_source 'rollout' needs solver 'ppo' (SAC's calls are too short to carry "
                              "learner episodes); set learner_source=episodes or solver=ppo")
        if not 0.0 <= self.alpha <= 1.0:
            raise ConfigError(f"alpha must lie in [0, 1] (probability of a reset-distribution reset), got {self.alpha}")
        for name in SIZES:
            if getattr(self, name) <= 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.algo != "bc" and not self.expert_data:
            raise ConfigError(f"expert_data is empty for env '{self.env}': set it in configs/envs.toml or with --set")
        if self.reset in ("offline", "mix") or self.algo == "bc_mix":
            if not self.offline_data:
                raise ConfigError(f"reset '{self.reset}' / algo '{self.algo}' needs offline_data; set --set offline_data=...")
        for name in SOLVERS:
            section = getattr(self, name)
            try:
                section.validate()
            except ValueError as err:  # "PPOConfig.x must ..." -> "ppo.x must ...", the key as --set spells it
                raise ConfigError(str(err).replace(f"{type(section).__name__}.", f"{name}.", 1)) from None
        return self

    def to_dict(self) -> dict:
        return _to_dict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, sort_keys=True)


def _to_dict(obj) -> dict:
    out = {}
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        out[f.name] = _to_dict(v) if dataclasses.is_dataclass(v) else (list(v) if isinstance(v, tuple) else v)
    return out
