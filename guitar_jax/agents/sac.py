"""Soft Actor-Critic as a pure, importable train step (Haarnoja et al. 2018, SB3 conventions).

    agent = sac.make(SACConfig(), venv, reward_fn, reward_params)
    state = agent.init(key)
    state, metrics = jax.jit(agent.step, donate_argnums=0)(state)
    states, metrics = jax.jit(jax.vmap(agent.step))(jax.vmap(agent.init)(keys))   # many seeds

One `step` = `train_freq` batched env steps (B = venv.num_envs envs each) into a device-resident
ring replay buffer, then `grad_steps` gradient steps inside one `lax.scan`, each on a fresh
minibatch sampled from the buffer and relabelled by the reward function (all minibatches of a
call are drawn and relabelled together before the scan, with the params of that call).

Reward function. `reward_fn(reward_params, obs [N, obs], action [N, act], next_obs [N, obs]) -> [N]`
is a static function of explicit params; the params live in `state.reward_params`, so the IRL
loop swaps in a new discriminator with `state.replace(reward_params=p)` without recompiling (as
long as the pytree structure and shapes stay the same). Every sampled minibatch is relabelled
with the current params at every gradient step. With `reward_fn=None` the env reward stored in
replay is used and `reward_params` is None.

Conventions follow stable-baselines3, whose SAC the paper used: critic loss
0.5 * sum_i mse(Q_i, y); entropy loss -log_alpha * (log_pi + target_entropy); target entropy
-act_size; alpha starts at 1 and uses plain Adam; the actor uses the just-updated critics and the
pre-update alpha; Polyak averaging of the targets after every gradient step. Unlike Brax, a
time-limit truncation bootstraps from the true next observation instead of being masked out.
gSDE (paper Table 1; `gsde=True`, the paper preset): the policy is an `SDEPolicyNetwork` and the
collector draws one noise matrix per env at the start of every `step` and holds it for its
`train_freq` env steps (SB3's sde_sample_freq=-1: new noise each rollout); the paper preset's one
env and train_freq 64 make that SB3's window at Table 1's train frequency, 64 env steps (16 envs x
4 steps would give 4). The losses use the network's state-dependent Gaussian (see SDEPolicyNetwork).
"""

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
from guitar_jax.policy import PolicyNetwork, PolicyParams, SDEPolicyNetwork
from guitar_jax.config import SACConfig
from guitar_jax.envs.rollout import record_transition, rollout
from guitar_jax.optim import make_optimizer
from guitar_jax.types import Transition

RewardFn = Callable[[Any, jax.Array, jax.Array, jax.Array], jax.Array]


@flax.struct.dataclass
class Learner:
    """Everything the gradient steps change.

    policy: PolicyParams (normaliser + actor weights); q, target_q: critic ensemble weights;
    log_alpha: [] log entropy temperature; *_opt: optimiser states; grad_steps: [] int32.
    """

    policy: PolicyParams
    q: Any
    target_q: Any
    log_alpha: jax.Array
    policy_opt: Any
    q_opt: Any
    alpha_opt: Any
    grad_steps: jax.Array


@flax.struct.dataclass
class SACState:
    """learner: Learner; env_state: TrainEnv state (leaves [B, ...]); replay: ReplayBuffer;
    reward_params: params of reward_fn (None without one); key: PRNG key; env_steps: [] int32
    env transitions collected so far."""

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
    """The env-free half of SAC: init(key) -> Learner; update(learner, replay, reward_params, key)
    -> (learner, metrics) runs cfg.grad_steps gradient steps in one lax.scan."""

    init: Callable[[jax.Array], Learner]
    update: Callable[..., tuple[Learner, dict]]
    network: PolicyNetwork
    critic: QEnsemble


class Agent(NamedTuple):
    """init(key) -> SACState; step(state) -> (state, metrics); network: the PolicyNetwork;
    policy(state) -> PolicyParams; learning: the env-free gradient-step half.
    init comes jitted (it composes with vmap and an outer jit): run eagerly, the MJX reset
    dispatches op by op, 4x slower than its compile."""

    init: Callable[[jax.Array], SACState]
    step: Callable[[SACState], tuple[SACState, dict]]
    network: PolicyNetwork
    policy: Callable[[SACState], PolicyParams]
    learning: Learning
    config: SACConfig


def check_reward_fn(reward_fn: RewardFn | None, reward_params: Any, obs_size: int, action_size: int, n: int) -> None:
    """Raises ValueError unless reward_fn(params, [n,obs], [n,act], [n,obs]) has shape [n]."""
    if reward_fn is None:
        return
    spec = lambda *s: jax.ShapeDtypeStruct(s, jnp.float32)
    try:
        out = jax.eval_shape(reward_fn, reward_params, spec(n, obs_size), spec(n, action_size), spec(n, obs_size))
    except Exception as err:
        raise ValueError(
            f"reward_fn(reward_params, obs [{n},{obs_size}], action [{n},{action_size}], next_obs [{n},{obs_size}]) "
            f"failed to trace: {type(err).__name__}: {err}"
        ) from err
    shape = getattr(out, "shape", None)
    if shape != (n,):
        raise ValueError(
            f"reward_fn must return rewards of shape [N] = ({n},) for a batch of N={n}, got {shape}; "
            f"return one scalar reward per transition (e.g. squeeze a trailing axis of size 1)"
        )


def make_learning(
    cfg: SACConfig,
    obs_size: int,
    action_size: int,
    reward_fn: RewardFn | None = None,
    decay_steps: int | None = None,
) -> Learning:
    """Builds the gradient-step half of SAC for obs/action sizes (no env needed; the benchmark uses it).

    Args:
      decay_steps: gradient steps over which a linear lr schedule falls to 0.
    """
    cfg.validate()
    if cfg.gsde:
        network = SDEPolicyNetwork(obs_size, action_size, tuple(cfg.hidden), log_std_init=cfg.gsde_log_std_init)
    else:
        network = PolicyNetwork(obs_size, action_size, tuple(cfg.hidden))
    critic = QEnsemble(hidden=tuple(cfg.hidden), n=cfg.n_critics, split_input=split_input_pays(obs_size))
    decay = decay_steps if cfg.lr_schedule == "linear" else None
    opt_kw = dict(decay_steps=decay, max_grad_norm=cfg.max_grad_norm)
    policy_opt = make_optimizer(cfg.learning_rate, optimistic=cfg.optimistic, **opt_kw)
    q_opt = make_optimizer(cfg.learning_rate, optimistic=cfg.optimistic, **opt_kw)
    alpha_opt = make_optimizer(cfg.learning_rate, optimistic=False, **opt_kw)
    target_entropy = -float(action_size) if cfg.target_entropy is None else float(cfg.target_entropy)
    unroll = 2 if obs_size <= 128 else 1  # gradient steps per scan iteration: fewer carry copies for small nets

    def init(key: jax.Array) -> Learner:
        k_pi, k_q = jax.random.split(key)
        policy = network.init(k_pi)
        q = critic.init(k_q, jnp.zeros((1, obs_size)), jnp.zeros((1, action_size)))
        log_alpha = jnp.asarray(jnp.log(cfg.init_alpha), jnp.float32)
        return Learner(
            policy=policy,
            q=q,
            target_q=jax.tree_util.tree_map(jnp.copy, q),  # distinct buffers: states can be donated
            log_alpha=log_alpha,
            policy_opt=policy_opt.init(policy.network),
            q_opt=q_opt.init(q),
            alpha_opt=alpha_opt.init(log_alpha),
            grad_steps=jnp.zeros((), jnp.int32),
        )

    def grad_step(learner: Learner, batch: Transition, reward: jax.Array, noise: jax.Array):
        noise_next, noise_pi = noise  # standard normals [batch, act] for a' ~ pi(.|s') and a ~ pi(.|s)
        policy = learner.policy
        norm = lambda x: running_statistics.normalize(x, policy.normalizer)
        obs_n, next_obs_n = norm(batch.obs), norm(batch.next_obs)
        alpha = jnp.exp(learner.log_alpha)

        # Critics: soft Bellman target from the target ensemble at a' ~ pi(.|s').
        next_action, next_log_prob = network.sample_from_noise(policy, batch.next_obs, noise_next)
        next_q = critic.apply(learner.target_q, next_obs_n, next_action)
        target = jax.vmap(soft_q_target, in_axes=(0, 0, 0, 0, None, None))(
            reward, batch.discount, next_q, next_log_prob, alpha, cfg.gamma
        )

        def critic_loss(q_params):
            q = critic.apply(q_params, obs_n, batch.action)
            # SB3: 0.5 * sum over critics of the batch-mean squared error.
            return 0.5 * jnp.sum(jnp.mean(jnp.square(q - target[:, None]), axis=0)), q

        (q_loss, q_pred), q_grads = jax.value_and_grad(critic_loss, has_aux=True)(learner.q)
        q_updates, q_opt_state = q_opt.update(q_grads, learner.q_opt, learner.q)
        q_params = optax.apply_updates(learner.q, q_updates)

        # Actor and temperature share one policy forward; alpha is the pre-update value.
        q_for_actor = q_params if cfg.actor_uses_updated_critic else learner.q

        def actor_alpha_loss(net_params, log_alpha):
            action, log_prob = network.sample_from_noise(policy.replace(network=net_params), batch.obs, noise_pi)
            q_pi = jnp.min(critic.apply(q_for_actor, obs_n, action), axis=-1)
            actor = jnp.mean(alpha * log_prob - q_pi)
            temp = -jnp.mean(log_alpha * jax.lax.stop_gradient(log_prob + target_entropy))
            return actor + temp, (actor, temp, log_prob)

        (_, (pi_loss, alpha_loss, log_prob)), (pi_grads, alpha_grad) = jax.value_and_grad(
            actor_alpha_loss, argnums=(0, 1), has_aux=True
        )(policy.network, learner.log_alpha)
        pi_updates, pi_opt_state = policy_opt.update(pi_grads, learner.policy_opt, policy.network)
        alpha_update, alpha_opt_state = alpha_opt.update(alpha_grad, learner.alpha_opt, learner.log_alpha)

        new = learner.replace(
            policy=policy.replace(network=optax.apply_updates(policy.network, pi_updates)),
            q=q_params,
            target_q=polyak(learner.target_q, q_params, cfg.tau),
            log_alpha=optax.apply_updates(learner.log_alpha, alpha_update),
            policy_opt=pi_opt_state,
            q_opt=q_opt_state,
            alpha_opt=alpha_opt_state,
            grad_steps=learner.grad_steps + 1,
        )
        metrics = {
            "train/critic_loss": q_loss,
            "train/actor_loss": pi_loss,
            "train/alpha_loss": alpha_loss,
            "train/alpha": alpha,
            "train/entropy": -jnp.mean(log_prob),
            "train/q": jnp.mean(q_pred),
            "train/reward": jnp.mean(reward),
        }
        return new, metrics

    def update(learner: Learner, buffer: replay_lib.ReplayBuffer, reward_params: Any, key: jax.Array):
        """cfg.grad_steps gradient steps, each on a fresh relabelled minibatch. Metrics are means."""

        # All minibatches of the call are drawn and relabelled at once, before the scan: the
        # reward params are fixed during a call, so this equals relabelling each minibatch at its
        # step, and one [grad_steps * batch] gather and reward matmul beat grad_steps small ones.
        # The policy's sampling noise is drawn here too: on CPU each jax.random.normal inside the
        # scan is a small threefry loop of its own, run twice per gradient step.
        k_sample, k_noise = jax.random.split(key)
        n = cfg.grad_steps * cfg.batch_size
        flat = replay_lib.sample(buffer, k_sample, n)
        if reward_fn is None:
            reward = flat.reward
        else:
            reward = reward_fn(reward_params, flat.obs, flat.action, flat.next_obs)
        chex.assert_shape(reward, (n,))
        per_step = lambda x: x.reshape((cfg.grad_steps, cfg.batch_size) + x.shape[1:])
        xs = (jax.tree_util.tree_map(per_step, flat), per_step(cfg.reward_scale * reward),
              jax.random.normal(k_noise, (cfg.grad_steps, 2, cfg.batch_size, action_size)))
        learner, metrics = jax.lax.scan(lambda learner, x: grad_step(learner, *x), learner, xs, unroll=unroll)
        return learner, jax.tree_util.tree_map(jnp.mean, metrics)

    return Learning(init=init, update=update, network=network, critic=critic)


def episode_metrics(dones: jax.Array, returns: jax.Array, lengths: jax.Array, physics_resets: jax.Array) -> dict:
    """Means over the episodes that ended in a rollout: dones, returns, lengths [...] -> scalars,
    and the fraction of its env steps that the physics guard undid (physics_resets [...] in {0, 1}).

    NaN when no episode ended (so averaging over steps in a host loop should use nanmean).
    """
    n = jnp.sum(dones)
    safe = jnp.maximum(n, 1.0)
    nan_if_none = lambda x: jnp.where(n > 0, x, jnp.nan)
    return {
        "train/episodes": n,
        "train/episode_return": nan_if_none(jnp.sum(dones * returns) / safe),
        "train/episode_length": nan_if_none(jnp.sum(dones * lengths) / safe),
        # a blown-up step is undone and ends its episode (MjxEnv.step): how often, so a run can tell
        "train/physics_reset_fraction": jnp.mean(physics_resets),
    }


def make(cfg: SACConfig, env, reward_fn: RewardFn | None = None, reward_params: Any = None) -> Agent:
    """SAC on a batched TrainEnv.

    Args:
      cfg: hyperparameters.
      env: a guitar_jax TrainEnv (batched, auto-resetting; B = env.num_envs).
      reward_fn: optional reward_fn(reward_params, obs [N,obs], action [N,act], next_obs [N,obs]) -> [N]
        used instead of the env reward (see the module docstring).
      reward_params: initial params of reward_fn, stored in every new state; replace them with
        `state.replace(reward_params=...)`. Must be None when reward_fn is None.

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
            f"SACConfig.buffer_size={cfg.buffer_size} is smaller than one step's transitions "
            f"train_freq * num_envs = {cfg.train_freq} * {num_envs} = {per_step}"
        )
    check_reward_fn(reward_fn, reward_params, obs_size, action_size, cfg.batch_size)
    learning_steps = max(cfg.total_env_steps - cfg.learning_starts, per_step)
    decay_steps = max(1, learning_steps // per_step * cfg.grad_steps)
    learning = make_learning(cfg, obs_size, action_size, reward_fn, decay_steps)
    network = learning.network

    def init(key: jax.Array) -> SACState:
        k_learn, k_env, k_state = jax.random.split(key, 3)
        return SACState(
            learner=learning.init(k_learn),
            env_state=env.reset(k_env),
            replay=replay_lib.init(cfg.buffer_size, obs_size, action_size),
            reward_params=reward_params,
            key=k_state,
            env_steps=jnp.zeros((), jnp.int32),
        )

    def collect(state: SACState, key: jax.Array):
        policy = state.learner.policy
        explore = state.env_steps < cfg.learning_starts
        if cfg.gsde:  # one noise matrix per env, held for this call's train_freq steps
            key, k_noise = jax.random.split(key)
            noise = network.exploration_matrices(policy, k_noise, num_envs)
            policy_action = lambda obs, k: network.sample_with(policy, obs, noise)
        else:
            policy_action = lambda obs, k: network.sample(policy, obs, k)[0]

        def act(env_state, k):
            k_pi, k_rand = jax.random.split(k)
            a_pi = policy_action(env_state.obs, k_pi)
            a_rand = jax.random.uniform(k_rand, a_pi.shape, minval=-1.0, maxval=1.0)
            return jnp.where(explore, a_rand, a_pi), None

        # refresh: the pool's pending resets are redrawn here, once per step, not per env step.
        env_state = env.refresh(state.env_state)
        env_state, (trs, (dones, rets, lens, resets)) = rollout(env.step, act, record_transition(env), env_state,
                                                        jax.random.split(key, cfg.train_freq))
        flat = jax.tree_util.tree_map(lambda x: x.reshape((per_step,) + x.shape[2:]), trs)
        return env_state, flat, episode_metrics(dones, rets, lens, resets)

    def step(state: SACState) -> tuple[SACState, dict]:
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
        # Before learning_starts the update metrics are NaN placeholders; train/grad_steps (0 until
        # the first update) tells a NaN check which NaNs are real.
        metrics = {**metrics, **ep_metrics, "train/env_steps": env_steps, "train/buffer_size": buffer.size,
                   "train/grad_steps": learner.grad_steps}
        new = state.replace(learner=learner, env_state=env_state, replay=buffer, key=key, env_steps=env_steps)
        return new, metrics

    return Agent(
        init=jax.jit(init), step=step, network=network, policy=lambda s: s.learner.policy, learning=learning, config=cfg
    )
