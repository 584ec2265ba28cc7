"""TD3+BC as a pure, importable train step (Fujimoto and Gu 2021), for online IRL on relabelled replay.

    agent = td3bc.make(TD3BCConfig(), venv, reward_fn, reward_params)
    state = agent.init(key)
    state, metrics = jax.jit(agent.pretrain_bc, static_argnums=3)(state, expert.transitions(), key, 10_000)
    state, metrics = jax.jit(agent.step, donate_argnums=0)(state)
    states, metrics = jax.jit(jax.vmap(agent.step))(jax.vmap(agent.init)(keys))   # many seeds

The same shape as `sac`: one `step` = `train_freq` batched env steps (B = venv.num_envs envs
each, actions with TD3's exploration noise) into the device-resident replay, then `grad_steps`
critic steps with an actor step and target update after every `policy_delay`-th, all in one
`lax.scan`; every minibatch is relabelled by `reward_fn` with `state.reward_params` (see `sac`).

TD3+BC, per gradient step on a minibatch (s, a, r, d, s'):
  critics: y = r + gamma * d * min_i Q'_i(s', clip(pi'(s') + clip(0.2 eps, -0.5, 0.5), -1, 1)),
           loss sum_i mean (Q_i(s, a) - y)^2;
  actor (every policy_delay-th step, after that step's critic update):
           -lambda * mean Q_1(s, pi(s)) + bc_weight * mean (pi(s) - a)^2, lambda = alpha / mean|Q_1|
           with the gradient stopped through lambda; then Polyak averaging (tau) of both targets.
Defaults are those of the public TD3+BC code: Adam lr 3e-4, batch 256, gamma 0.99, tau 0.005,
policy noise 0.2, noise clip 0.5, delay 2, alpha 2.5; exploration noise 0.1 is TD3's. States are
normalised by the mean/std of every state the solver has trained on (the pretraining dataset's,
then the replay's, one running normaliser as in `sac`), TD3+BC's normalisation by its dataset.

What the paper says (appendix, D4RL tasks): "For our policy optimizer in every algorithm, we build
upon the TD3+BC implementation of Fujimoto and Gu with the default hyperparameters"; its BC
baseline runs "the TD3+BC optimizer for 500,000 steps while zeroing out the component of the actor
update that depends on rewards"; on Antmaze-Large "all IRL algorithms are pretrained with 10,000
steps of behavioral cloning on the expert dataset"; on the block and time mazes they are not. It
does not say whether the BC term stays on in the IRL solver, nor on which actions. The public
TD3+BC of jren03/garage (the code of Ren et al. 2024's hybrid IRL, which the paper cites for its
maze observations; read, not copied; REFERENCE.md's "BC term off") drops the BC term on batches from the learner's buffer alone (keeping lambda's
normalisation), and its BC pretraining samples the expert buffer with the Q term zeroed while the
critics go on training on the discriminator's rewards; it uses optimistic Adam.

What this module does: `TD3BCConfig()` is TD3+BC as published, the BC term on the replay
batch's actions (the solver's own replay: a pull towards its past behaviour). The actor loss
covers the variants by two fields:
  alpha=2.5, bc_weight=1 (default)  TD3+BC;
  alpha=2.5, bc_weight=0            the public IRL code's solver (normalised Q term, no BC term);
  alpha=None, bc_weight=0           pure TD3 (lambda = 1: -mean Q_1);
  alpha=0, bc_weight=1              the BC baseline (lambda = 0: the actor reads no critic).
`optimistic=True` gives the public code's optimistic Adam. `pretrain_bc` is the TD3+BC optimizer
with the Q term zeroed on a fixed dataset (the 10k-step pretraining): every pretraining step
updates the critics, the actor and both targets, with no delay, since an actor loss that reads no
critic gains nothing by waiting for it. The 500k-step BC baseline (`behaviour_clone`) is the same
actor steps without the critics' (`train_critics=False`): nothing it returns reads them.
"""

import dataclasses
import functools
from typing import Any, Callable, NamedTuple

import chex
import flax.struct
import jax
import jax.numpy as jnp
import optax
from brax.training.acme import running_statistics

from guitar_jax.agents import replay as replay_lib
from guitar_jax.agents.critic import QEnsemble, split_input_pays
from guitar_jax.agents.losses import polyak, soft_q_target
from guitar_jax.policy import DeterministicPolicyNetwork, PolicyParams
from guitar_jax.agents.sac import RewardFn, check_reward_fn, episode_metrics
from guitar_jax.config import TD3BCConfig
from guitar_jax.envs.rollout import record_transition, rollout
from guitar_jax.optim import make_optimizer
from guitar_jax.types import Transition


# ---------------------------------------------------------------------------------------------
# The losses, pure and tested against numbers worked out by hand (tests/test_td3bc.py).


def smoothed_target_action(target_action: jax.Array, noise: jax.Array, policy_noise: float,
                           noise_clip: float) -> jax.Array:
    """TD3's target-policy smoothing for one next state: [act] -> [act].

    clip(pi'(s') + clip(policy_noise * noise, -noise_clip, noise_clip), -1, 1), noise ~ N(0, I).
    """
    chex.assert_rank([target_action, noise], 1)
    chex.assert_equal_shape([target_action, noise])
    eps = jnp.clip(policy_noise * noise, -noise_clip, noise_clip)
    return jnp.clip(target_action + eps, -1.0, 1.0)


def td3_target(reward: jax.Array, discount: jax.Array, next_q: jax.Array, gamma: float) -> jax.Array:
    """y = r + gamma * d * min_i Q'_i(s', a~') for one transition (d = 0 at a termination only).

    reward [], discount [], next_q [n_critics] (the target critics at the smoothed action) -> [],
    gradients stopped. SAC's soft target with no entropy term.
    """
    zero = jnp.zeros((), next_q.dtype)
    return soft_q_target(reward, discount, next_q, zero, zero, gamma)


def twin_critic_loss(q: jax.Array, target: jax.Array) -> jax.Array:
    """sum_i mean_b (q[b, i] - target[b])^2 (TD3: one mse per critic, summed): [B, n], [B] -> []."""
    chex.assert_rank([q, target], [2, 1])
    chex.assert_equal_shape_prefix([q, target], 1)
    return jnp.sum(jnp.mean(jnp.square(q - target[:, None]), axis=0))


def q_weight(q1: jax.Array, alpha: float | None) -> jax.Array:
    """lambda of the actor loss from Q_1(s, pi(s)) [B]: alpha / mean|Q_1| (gradient stopped),
    0 for alpha=0 (BC), 1 for alpha=None (TD3)."""
    chex.assert_rank(q1, 1)
    if alpha is None:
        return jnp.ones((), q1.dtype)
    if alpha == 0:
        return jnp.zeros((), q1.dtype)
    # The floor only keeps an all-zero critic from dividing by zero; it never binds in practice.
    return jax.lax.stop_gradient(alpha / jnp.maximum(jnp.mean(jnp.abs(q1)), 1e-8))


def actor_loss(q1: jax.Array, pi_action: jax.Array, data_action: jax.Array, alpha: float | None,
               bc_weight: float) -> tuple[jax.Array, dict]:
    """TD3+BC's actor loss: -lambda * mean Q_1(s, pi(s)) + bc_weight * mean (pi(s) - a)^2.

    Args:
      q1: [B] the first critic at (s, pi(s)).
      pi_action: [B, act] pi(s).
      data_action: [B, act] the batch's actions a.
      alpha, bc_weight: see TD3BCConfig (lambda from `q_weight`).

    Returns:
      (loss [], {"lambda", "bc_mse"}): the mse is the mean over batch and action entries.
    """
    chex.assert_rank([q1, pi_action, data_action], [1, 2, 2])
    chex.assert_equal_shape([pi_action, data_action])
    chex.assert_equal_shape_prefix([q1, pi_action], 1)
    lam = q_weight(q1, alpha)
    mse = jnp.mean(jnp.square(pi_action - data_action))
    return -lam * jnp.mean(q1) + bc_weight * mse, {"lambda": lam, "bc_mse": mse}


# ---------------------------------------------------------------------------------------------
# State.


@flax.struct.dataclass
class Learner:
    """Everything the gradient steps change.

    policy: PolicyParams (normaliser + actor weights); target_actor: target actor weights;
    q, target_q: twin critic weights; *_opt: optimiser states; grad_steps: [] int32 online critic
    steps; pretrain_steps: [] int32 `pretrain_bc` steps.
    """

    policy: PolicyParams
    target_actor: Any
    q: Any
    target_q: Any
    policy_opt: Any
    q_opt: Any
    grad_steps: jax.Array
    pretrain_steps: jax.Array


@flax.struct.dataclass
class TD3BCState:
    """learner: Learner; env_state: TrainEnv state (leaves [B, ...]); replay: ReplayBuffer;
    reward_params: params of reward_fn (None without one); key: PRNG key; env_steps: [] int32."""

    learner: Learner
    env_state: Any
    replay: replay_lib.ReplayBuffer
    reward_params: Any
    key: jax.Array
    env_steps: jax.Array

    @property
    def policy(self) -> PolicyParams:
        return self.learner.policy


class Learning(NamedTuple):
    """The env-free half: init(key) -> Learner; update(learner, replay, reward_params, key) ->
    (learner, metrics): cfg.grad_steps critic steps with the delayed actor steps, in one lax.scan;
    pretrain(learner, data, reward_params, key, steps) -> (learner, metrics): `steps` (static)
    gradient steps with the Q term off on minibatches of the Transition `data` [N]."""

    init: Callable[[jax.Array], Learner]
    update: Callable[..., tuple[Learner, dict]]
    pretrain: Callable[..., tuple[Learner, dict]]
    network: DeterministicPolicyNetwork
    critic: QEnsemble


class Agent(NamedTuple):
    """init(key) -> TD3BCState (jitted, as sac's); step(state) -> (state, metrics);
    pretrain_bc(state, data, key, steps) -> (state, metrics); network; policy(state) -> PolicyParams;
    learning: the env-free half; config."""

    init: Callable[[jax.Array], TD3BCState]
    step: Callable[[TD3BCState], tuple[TD3BCState, dict]]
    pretrain_bc: Callable[..., tuple[TD3BCState, dict]]
    network: DeterministicPolicyNetwork
    policy: Callable[[TD3BCState], PolicyParams]
    learning: Learning
    config: TD3BCConfig


def make_learning(cfg: TD3BCConfig, obs_size: int, action_size: int, reward_fn: RewardFn | None = None) -> Learning:
    """Builds the gradient-step half of TD3+BC for obs/action sizes (no env needed)."""
    cfg.validate()
    network = DeterministicPolicyNetwork(obs_size, action_size, cfg.hidden, exploration_std=cfg.exploration_noise)
    critic = QEnsemble(hidden=cfg.hidden, n=2, split_input=split_input_pays(obs_size))
    policy_opt = make_optimizer(cfg.actor_lr, optimistic=cfg.optimistic)
    q_opt = make_optimizer(cfg.critic_lr, optimistic=cfg.optimistic)
    smooth = jax.vmap(smoothed_target_action, in_axes=(0, 0, None, None))
    targets = jax.vmap(td3_target, in_axes=(0, 0, 0, None))

    def init(key: jax.Array) -> Learner:
        k_pi, k_q = jax.random.split(key)
        policy = network.init(k_pi)
        q = critic.init(k_q, jnp.zeros((1, obs_size)), jnp.zeros((1, action_size)))
        copy = lambda tree: jax.tree_util.tree_map(jnp.copy, tree)  # distinct buffers: states can be donated
        zero = jnp.zeros((), jnp.int32)
        return Learner(policy=policy, target_actor=copy(policy.network), q=q, target_q=copy(q),
                       policy_opt=policy_opt.init(policy.network), q_opt=q_opt.init(q), grad_steps=zero,
                       pretrain_steps=zero)

    def critic_step(learner: Learner, batch: Transition, reward: jax.Array, noise: jax.Array):
        """One critic update; noise [B, act] standard normal for the target smoothing."""
        policy = learner.policy
        norm = lambda x: running_statistics.normalize(x, policy.normalizer)
        next_action = smooth(network.mode(policy.replace(network=learner.target_actor), batch.next_obs), noise,
                             cfg.policy_noise, cfg.noise_clip)
        next_q = critic.apply(learner.target_q, norm(batch.next_obs), next_action)
        target = targets(reward, batch.discount, next_q, cfg.gamma)
        obs_n = norm(batch.obs)

        def loss(q_params):
            q = critic.apply(q_params, obs_n, batch.action)
            return twin_critic_loss(q, target), q

        (q_loss, q_pred), grads = jax.value_and_grad(loss, has_aux=True)(learner.q)
        updates, q_opt_state = q_opt.update(grads, learner.q_opt, learner.q)
        learner = learner.replace(q=optax.apply_updates(learner.q, updates), q_opt=q_opt_state)
        return learner, {"train/critic_loss": q_loss, "train/q": jnp.mean(q_pred), "train/target_q": jnp.mean(target)}

    def actor_step(learner: Learner, batch: Transition, alpha: float | None):
        """One actor update against the current critics, then Polyak averaging of both targets."""
        policy = learner.policy
        obs_n = running_statistics.normalize(batch.obs, policy.normalizer)

        def loss(weights):
            pi = network.mode(policy.replace(network=weights), batch.obs)
            q1 = critic.apply(learner.q, obs_n, pi)[:, 0]
            return actor_loss(q1, pi, batch.action, alpha, cfg.bc_weight)

        (pi_loss, aux), grads = jax.value_and_grad(loss, has_aux=True)(policy.network)
        updates, pi_opt_state = policy_opt.update(grads, learner.policy_opt, policy.network)
        weights = optax.apply_updates(policy.network, updates)
        learner = learner.replace(
            policy=policy.replace(network=weights),
            policy_opt=pi_opt_state,
            target_actor=polyak(learner.target_actor, weights, cfg.tau),
            target_q=polyak(learner.target_q, learner.q, cfg.tau),
        )
        return learner, {"train/actor_loss": pi_loss, "train/lambda": aux["lambda"], "train/bc_mse": aux["bc_mse"]}

    def relabel(flat: Transition, reward_params: Any) -> jax.Array:
        reward = flat.reward if reward_fn is None else reward_fn(reward_params, flat.obs, flat.action, flat.next_obs)
        chex.assert_shape(reward, flat.reward.shape)
        return cfg.reward_scale * reward

    def minibatches(flat: Transition, reward: jax.Array, key: jax.Array, lead: tuple[int, ...]):
        """[prod(lead) * batch] rows -> leaves [*lead, batch, ...], and smoothing noise of that shape."""
        shape = lambda x: x.reshape(lead + (cfg.batch_size,) + x.shape[1:])
        noise = jax.random.normal(key, lead + (cfg.batch_size, action_size))
        return jax.tree_util.tree_map(shape, flat), shape(reward), noise

    def update(learner: Learner, buffer: replay_lib.ReplayBuffer, reward_params: Any, key: jax.Array):
        """cfg.grad_steps critic steps, an actor step after every policy_delay-th. Metrics are means."""
        # As in sac: all minibatches of the call are drawn, relabelled and given their noise at once.
        k_sample, k_noise = jax.random.split(key)
        delay = cfg.policy_delay
        flat = replay_lib.sample(buffer, k_sample, cfg.grad_steps * cfg.batch_size)
        xs = minibatches(flat, relabel(flat, reward_params), k_noise, (cfg.grad_steps // delay, delay))

        def delayed(learner, x):
            batches, rewards, noise = x
            critic_metrics = []
            for i in range(delay):  # the delay's critic steps, then the actor on the last one's batch
                batch = jax.tree_util.tree_map(lambda leaf: leaf[i], batches)
                learner, m = critic_step(learner, batch, rewards[i], noise[i])
                critic_metrics.append(m)
            learner, actor_metrics = actor_step(learner, batch, cfg.alpha)
            critic_mean = jax.tree_util.tree_map(lambda *v: jnp.mean(jnp.stack(v)), *critic_metrics)
            return learner.replace(grad_steps=learner.grad_steps + delay), {**critic_mean, **actor_metrics}

        learner, metrics = jax.lax.scan(delayed, learner, xs)
        metrics = jax.tree_util.tree_map(jnp.mean, metrics)
        return learner, {**metrics, "train/reward": jnp.mean(xs[1])}

    def pretrain(learner: Learner, data: Transition, reward_params: Any, key: jax.Array, steps: int,
                 train_critics: bool = True):
        """`steps` pretraining steps (critic, actor with the Q term off, targets) on minibatches
        drawn uniformly with replacement from data [N]; relabelled as in `update`. train_critics
        (static) False skips the critic steps: the actor, whose Q term is off, comes out the same."""
        chex.assert_rank(data.reward, 1)
        if cfg.bc_weight == 0:
            raise ValueError("pretrain_bc needs TD3BCConfig.bc_weight > 0 (its actor loss is the BC term alone)")
        if cfg.normalize_observations:  # TD3+BC normalises by its dataset's mean and std
            normalizer = running_statistics.update(learner.policy.normalizer, data.obs)
            learner = learner.replace(policy=learner.policy.replace(normalizer=normalizer))
        k_idx, k_noise = jax.random.split(key)
        idx = jax.random.randint(k_idx, (steps * cfg.batch_size,), 0, data.reward.shape[0])
        flat = jax.tree_util.tree_map(lambda x: x[idx], data)
        xs = minibatches(flat, relabel(flat, reward_params), k_noise, (steps,))

        def one(learner, x):
            learner, critic_metrics = critic_step(learner, *x) if train_critics else (learner, {})
            learner, actor_metrics = actor_step(learner, x[0], 0.0)
            return learner.replace(pretrain_steps=learner.pretrain_steps + 1), {**critic_metrics, **actor_metrics}

        learner, metrics = jax.lax.scan(one, learner, xs)
        return learner, {k.replace("train/", "pretrain/"): jnp.mean(v) for k, v in metrics.items()}

    return Learning(init=init, update=update, pretrain=pretrain, network=network, critic=critic)


def make(cfg: TD3BCConfig, env, reward_fn: RewardFn | None = None, reward_params: Any = None) -> Agent:
    """TD3+BC on a batched TrainEnv; arguments and errors as `sac.make`.

    Args:
      cfg: hyperparameters.
      env: a guitar_jax TrainEnv (batched, auto-resetting; B = env.num_envs).
      reward_fn: optional reward_fn(reward_params, obs [N,obs], action [N,act], next_obs [N,obs]) -> [N]
        used instead of the env reward; swap params with `state.replace(reward_params=...)`.
      reward_params: initial params of reward_fn. Must be None when reward_fn is None.

    Raises:
      ValueError: for a reward_fn of the wrong output shape or inconsistent sizes.
    """
    cfg.validate()
    if reward_fn is None and reward_params is not None:
        raise ValueError("reward_params were given without a reward_fn; pass reward_fn or drop reward_params")
    num_envs = int(env.num_envs)
    obs_size, action_size = int(env.observation_size), int(env.action_size)
    per_step = cfg.train_freq * num_envs
    if per_step > cfg.buffer_size:
        raise ValueError(
            f"TD3BCConfig.buffer_size={cfg.buffer_size} is smaller than one step's transitions "
            f"train_freq * num_envs = {cfg.train_freq} * {num_envs} = {per_step}")
    check_reward_fn(reward_fn, reward_params, obs_size, action_size, cfg.batch_size)
    learning = make_learning(cfg, obs_size, action_size, reward_fn)
    network = learning.network

    def init(key: jax.Array) -> TD3BCState:
        k_learn, k_env, k_state = jax.random.split(key, 3)
        return TD3BCState(
            learner=learning.init(k_learn),
            env_state=env.reset(k_env),
            replay=replay_lib.init(cfg.buffer_size, obs_size, action_size),
            reward_params=reward_params,
            key=k_state,
            env_steps=jnp.zeros((), jnp.int32),
        )

    def collect(state: TD3BCState, key: jax.Array):
        policy = state.learner.policy
        explore = state.env_steps < cfg.learning_starts

        def act(env_state, k):
            k_pi, k_rand = jax.random.split(k)
            a_pi = network.sample(policy, env_state.obs, k_pi)[0]
            a_rand = jax.random.uniform(k_rand, a_pi.shape, minval=-1.0, maxval=1.0)
            return jnp.where(explore, a_rand, a_pi), None

        env_state = env.refresh(state.env_state)  # the pool's pending resets, once per step (see sac)
        env_state, (trs, (dones, rets, lens, resets)) = rollout(env.step, act, record_transition(env), env_state,
                                                        jax.random.split(key, cfg.train_freq))
        flat = jax.tree_util.tree_map(lambda x: x.reshape((per_step,) + x.shape[2:]), trs)
        return env_state, flat, episode_metrics(dones, rets, lens, resets)

    def step(state: TD3BCState) -> tuple[TD3BCState, dict]:
        key, k_collect, k_learn = jax.random.split(state.key, 3)
        env_state, flat, ep_metrics = collect(state, k_collect)
        learner = state.learner
        if cfg.normalize_observations:
            normalizer = running_statistics.update(learner.policy.normalizer, flat.obs)
            learner = learner.replace(policy=learner.policy.replace(normalizer=normalizer))
        buffer = replay_lib.insert(state.replay, flat)
        env_steps = state.env_steps + per_step

        def learn(learner):
            return learning.update(learner, buffer, state.reward_params, k_learn)

        def skip(learner):
            shapes = jax.eval_shape(learn, learner)[1]
            return learner, jax.tree_util.tree_map(lambda s: jnp.full(s.shape, jnp.nan, s.dtype), shapes)

        learner, metrics = jax.lax.cond(env_steps >= cfg.learning_starts, learn, skip, learner)
        # Before learning_starts the update metrics are NaN placeholders (train/grad_steps is 0).
        metrics = {**metrics, **ep_metrics, "train/env_steps": env_steps, "train/buffer_size": buffer.size,
                   "train/grad_steps": learner.grad_steps}
        new = state.replace(learner=learner, env_state=env_state, replay=buffer, key=key, env_steps=env_steps)
        return new, metrics

    def pretrain_bc(state: TD3BCState, data: Transition, key: jax.Array, steps: int):
        """`steps` (static) BC pretraining steps on data [N] (e.g. `Dataset.transitions()`), relabelled
        with state.reward_params; the normaliser first takes in data's states (on every call: a
        pretraining split into calls on the same data keeps its mean and std). -> (state, metrics)."""
        if not (isinstance(steps, int) and steps > 0):
            raise ValueError(f"pretrain_bc steps must be a positive int (static under jit), got {steps!r}")
        if data.obs.shape[-1] != obs_size or data.action.shape[-1] != action_size:
            raise ValueError(f"pretrain_bc data has obs/action widths {data.obs.shape[-1]}/{data.action.shape[-1]}, "
                             f"the env has {obs_size}/{action_size}")
        learner, metrics = learning.pretrain(state.learner, data, state.reward_params, key, steps)
        return state.replace(learner=learner), metrics

    return Agent(init=jax.jit(init), step=step, pretrain_bc=pretrain_bc, network=network,
                 policy=lambda s: s.learner.policy, learning=learning, config=cfg)


# Pretraining steps per compiled call of `behaviour_clone`: `pretrain` gathers all of a call's
# minibatches at once, 256 rows a step, so 500k steps in one call would hold 128M rows.
BC_CHUNK = 2_000


def _chunks(steps: int) -> list[int]:
    """The steps of each compiled pretraining call: BC_CHUNK each, the remainder last."""
    return [BC_CHUNK] * (steps // BC_CHUNK) + ([steps % BC_CHUNK] if steps % BC_CHUNK else [])


def _bc_learning(cfg: TD3BCConfig, data: Transition, steps: int):
    """TD3+BC's learning pieces with the actor's Q term zeroed (alpha 0, BC weight 1), for data's sizes."""
    if not (isinstance(steps, int) and steps > 0):
        raise ValueError(f"behaviour_clone steps must be a positive int, got {steps!r}")
    return make_learning(dataclasses.replace(cfg, alpha=0.0, bc_weight=1.0), data.obs.shape[-1],
                         data.action.shape[-1])


def behaviour_clone(cfg: TD3BCConfig, data: Transition, key: jax.Array, steps: int
                    ) -> tuple[DeterministicPolicyNetwork, PolicyParams, dict]:
    """The paper's maze BC baseline: "the TD3+BC optimizer for `steps` steps while zeroing out the
    component of the actor update that depends on rewards", on data [N] (e.g. the expert's
    `Dataset.transitions()`): `pretrain` (actor loss mean (pi(s) - a)^2 through TD3+BC's
    deterministic actor and its data normalisation) in chunks of BC_CHUNK steps. The critics are
    not trained: with the Q term zeroed the actor never reads them, so it is the actor that training
    them beside it gives (a test checks), at a fraction of the cost (benchmarks/maze_bc.py).

    Returns:
      (network, params, metrics): the deterministic actor, its PolicyParams, and the last
      chunk's means ("pretrain/bc_mse", ...) plus "pretrain/steps".
    """
    learning = _bc_learning(cfg, data, steps)
    pretrain = jax.jit(functools.partial(learning.pretrain, train_critics=False), static_argnums=4)
    k_init, key = jax.random.split(key)
    learner, metrics = learning.init(k_init), {}
    sizes = _chunks(steps)
    for size, k in zip(sizes, jax.random.split(key, len(sizes))):
        learner, metrics = pretrain(learner, data, None, k, size)
    return learning.network, learner.policy, {**metrics, "pretrain/steps": learner.pretrain_steps}


def behaviour_clone_seeds(cfg: TD3BCConfig, data: Transition, keys: jax.Array, steps: int
                          ) -> tuple[DeterministicPolicyNetwork, PolicyParams, dict]:
    """`behaviour_clone` for every key of keys [S] in one vmapped program: seed s gets what
    `behaviour_clone(cfg, data, keys[s], steps)` gives (the same keys; equal up to float32
    rounding). The data is shared, not copied per seed; each chunk gathers S * BC_CHUNK minibatches.

    Returns:
      (network, params with leaves [S, ...], the last chunk's metrics with leaves [S]).
    """
    learning = _bc_learning(cfg, data, steps)

    def pretrain(learners, data, keys, size):  # data closed over by the vmap, so unmapped
        return jax.vmap(lambda learner, k: learning.pretrain(learner, data, None, k, size, train_critics=False))(
            learners, keys)

    pretrain = jax.jit(pretrain, static_argnums=3)
    split = jax.vmap(jax.random.split)(keys)  # [S, 2]: each seed's (k_init, key), as in `behaviour_clone`
    learners, metrics = jax.jit(jax.vmap(learning.init))(split[:, 0]), {}
    sizes = _chunks(steps)
    chunk_keys = jax.vmap(lambda k: jax.random.split(k, len(sizes)))(split[:, 1])  # [S, chunks]
    for i, size in enumerate(sizes):
        learners, metrics = pretrain(learners, data, chunk_keys[:, i], size)
    return learning.network, learners.policy, {**metrics, "pretrain/steps": learners.pretrain_steps}
