"""Proximal Policy Optimisation as a pure, importable train step (Brax conventions and defaults).

    agent = ppo.make(PPOConfig(), venv, reward_fn, reward_params)
    state = agent.init(key)
    state, metrics = jax.jit(agent.step)(state)
    states, metrics = jax.jit(jax.vmap(agent.step))(jax.vmap(agent.init)(keys))   # many seeds

One `step` collects `num_unrolls` consecutive unrolls of `unroll_length` steps over the
B = venv.num_envs envs (Brax collects batch_size * num_minibatches / num_envs unrolls per
training step; the defaults reproduce its Ant setting), relabels the rewards with reward_fn if one
is given, adds the batch to the observation statistics, and runs `num_updates_per_batch` epochs
over `num_minibatches` shuffled minibatches of whole unrolls, each computing its GAE, all inside
one jitted function.

Reward function: as in sac.py, `reward_fn(reward_params, obs [N,obs], action [N,act],
next_obs [N,obs]) -> [N]` with the params in `state.reward_params`, applied to every rollout.

Brax's orders, with which our PPO learnt Ant as Brax's ppo.train does (H200, 2026-12-21, 20M env
steps, 3 seeds): the batch enters the observation statistics before the SGD epochs, GAE is
recomputed in every minibatch of whole unrolls with the current value net, and the advantage is
Brax's one-step advantage on the lambda-returns (losses.lambda_return_advantage). One departure:
V of the true next observation is used at time-limit truncations (Brax zeroes those steps'
advantages). The networks' activation is swish, Brax's.
"""

from typing import Any, Callable, NamedTuple

import chex
import flax.struct
import jax
import jax.numpy as jnp
import optax
from brax.training.acme import running_statistics

from guitar_jax.agents import losses
from guitar_jax.agents.critic import ValueNet
from guitar_jax.policy import PolicyNetwork, PolicyParams
from guitar_jax.agents.sac import RewardFn, check_reward_fn, episode_metrics
from guitar_jax.config import PPOConfig
from guitar_jax.nets import tanh_gaussian_log_prob
from guitar_jax.envs.rollout import episode_info, rollout
from guitar_jax.optim import make_optimizer


@flax.struct.dataclass
class PPOState:
    """policy: PolicyParams; value: value-net weights; opt: optimiser state of (policy.network,
    value); env_state: TrainEnv state (leaves [B, ...]); reward_params: params of reward_fn (None
    without one); key: PRNG key; env_steps, updates: [] int32 counters."""

    policy: PolicyParams
    value: Any
    opt: Any
    env_state: Any
    reward_params: Any
    key: jax.Array
    env_steps: jax.Array
    updates: jax.Array


@flax.struct.dataclass
class Rollout:
    """One batch of experience; leaves [U, T, B, ...] (unrolls, time, envs), flattened for SGD.

    obs, next_obs: [.., obs]; raw_action: [.., act] pre-tanh action u (the env got tanh(u));
    log_prob: [..] behaviour log pi(u|s); reward, discount, done: [..].
    """

    obs: jax.Array
    raw_action: jax.Array
    log_prob: jax.Array
    reward: jax.Array
    discount: jax.Array
    done: jax.Array
    next_obs: jax.Array


class LearnerSamples(NamedTuple):
    """The (s, a) of a batch's last `learner_envs` envs: [U * T * L, ...] in [unroll, time, env]
    order, a = the action the env got (tanh of the raw action)."""

    obs: jax.Array
    action: jax.Array


class Agent(NamedTuple):
    """init(key) -> PPOState; step(state) -> (state, metrics); step_with_samples(state) ->
    (state, metrics, LearnerSamples of the batch's learner envs); network: the PolicyNetwork;
    policy(state) -> PolicyParams.
    init comes jitted (it composes with vmap and an outer jit): run eagerly, the MJX reset
    dispatches op by op, 4x slower than its compile."""

    init: Callable[[jax.Array], PPOState]
    step: Callable[[PPOState], tuple[PPOState, dict]]
    step_with_samples: Callable[[PPOState], tuple[PPOState, dict, LearnerSamples]]
    network: PolicyNetwork
    policy: Callable[[PPOState], PolicyParams]
    config: PPOConfig


def tanh_gaussian_entropy(mean: jax.Array, log_std: jax.Array, key: jax.Array) -> jax.Array:
    """Entropy of tanh(u), u ~ N(mean, std^2), estimated with one reparameterised sample (as Brax).

    H = H[N(mean, std)] + E[log |d tanh(u)/du|]; shapes [..., act] -> [...].
    """
    u = mean + jnp.exp(log_std) * jax.random.normal(key, mean.shape)
    gauss = 0.5 + 0.5 * jnp.log(2.0 * jnp.pi) + log_std
    log_det = 2.0 * (jnp.log(2.0) - u - jax.nn.softplus(-2.0 * u))
    return jnp.sum(gauss + log_det, axis=-1)


def make(cfg: PPOConfig, env, reward_fn: RewardFn | None = None, reward_params: Any = None,
         learner_envs: int = 0) -> Agent:
    """PPO on a batched TrainEnv.

    Args:
      cfg: hyperparameters.
      env: a guitar_jax TrainEnv (batched, auto-resetting; B = env.num_envs).
      reward_fn: optional reward_fn(reward_params, obs [N,obs], action [N,act], next_obs [N,obs]) -> [N]
        used instead of the env reward.
      reward_params: initial params of reward_fn, stored in every new state.
      learner_envs: L, the last envs of the batch whose (s, a) `step_with_samples` returns: the IRL
        loop's learner samples, from envs that reset to the start distribution only
        (TrainEnv(learner_envs=L)), collected by the same batched env steps as the PPO batch.

    Raises:
      ValueError: for sizes that do not divide into minibatches or a reward_fn of the wrong shape.
    """
    cfg.validate()
    if reward_fn is None and reward_params is not None:
        raise ValueError("reward_params were given without a reward_fn; pass reward_fn or drop reward_params")
    num_envs = int(env.num_envs)
    obs_size, action_size = int(env.observation_size), int(env.action_size)
    batch = cfg.num_unrolls * cfg.unroll_length * num_envs
    sequences = cfg.num_unrolls * num_envs  # unrolls of unroll_length steps in a batch
    if sequences % cfg.num_minibatches:  # minibatches are whole unrolls
        raise ValueError(
            f"PPOConfig.num_minibatches={cfg.num_minibatches} must divide the batch's "
            f"num_unrolls * num_envs = {cfg.num_unrolls} * {num_envs} = {sequences} unrolls; change num_minibatches, "
            f"num_unrolls or num_envs")
    check_reward_fn(reward_fn, reward_params, obs_size, action_size, batch)
    if not 0 <= learner_envs <= num_envs:
        raise ValueError(f"learner_envs must lie in [0, num_envs={num_envs}], got {learner_envs}")

    network = PolicyNetwork(obs_size, action_size, tuple(cfg.policy_hidden), cfg.activation)
    value_net = ValueNet(hidden=tuple(cfg.value_hidden), activation=cfg.activation)
    updates_per_step = cfg.num_updates_per_batch * cfg.num_minibatches
    decay = max(1, cfg.total_env_steps // batch * updates_per_step) if cfg.lr_schedule == "linear" else None
    opt = make_optimizer(cfg.learning_rate, decay_steps=decay, optimistic=cfg.optimistic, max_grad_norm=cfg.max_grad_norm)

    def init(key: jax.Array) -> PPOState:
        k_pi, k_v, k_env, k_state = jax.random.split(key, 4)
        policy = network.init(k_pi)
        value = value_net.init(k_v, jnp.zeros((1, obs_size)))
        return PPOState(
            policy=policy,
            value=value,
            opt=opt.init((policy.network, value)),
            env_state=env.reset(k_env),
            reward_params=reward_params,
            key=k_state,
            env_steps=jnp.zeros((), jnp.int32),
            updates=jnp.zeros((), jnp.int32),
        )

    def collect(policy: PolicyParams, env_state, key: jax.Array):
        """num_unrolls x unroll_length steps of all envs -> (env_state, Rollout [U, T, B, ...], episode info)."""

        def act(env_state, k):
            mean, log_std = network.distribution(policy, env_state.obs)
            u = mean + jnp.exp(log_std) * jax.random.normal(k, mean.shape)
            return jnp.tanh(u), (u, tanh_gaussian_log_prob(u, mean, log_std))

        def record(env_state, action, aux, nxt):
            (u, log_prob), tr = aux, env.transition(env_state, action, nxt)
            done = jnp.maximum(1.0 - tr.discount, tr.truncation)
            step = Rollout(obs=tr.obs, raw_action=u, log_prob=log_prob, reward=tr.reward,
                           discount=tr.discount, done=done, next_obs=tr.next_obs)
            return step, episode_info(nxt)

        def unroll(env_state, k):
            return rollout(env.step, act, record, env_state, jax.random.split(k, cfg.unroll_length))

        env_state, (data, (dones, rets, lens, resets)) = jax.lax.scan(unroll, env_state, jax.random.split(key, cfg.num_unrolls))
        return env_state, data, episode_metrics(dones, rets, lens, resets)

    def minibatch_gae(value_params, normalizer, mb):
        """(V(s) with gradients, dict of flat [M * T] rows with advantage and target)
        for minibatch `mb` of whole unrolls ([M, T, ...]), GAE from the current value net.

        V(s'_t) is V(s_{t+1}) inside the unroll (where s'_t = s_{t+1}, or a termination zeroes the
        term), and V of the unroll's last next observation (a forward without gradients: the
        backward pass covers the T observations only) at its end; at a time-limit truncation inside
        it, V(s'_t) comes from the rollout's value net (mb["truncation_value"], rare), so no second
        forward over all next observations runs.
        """
        normalize = lambda x: running_statistics.normalize(x, normalizer)
        v = value_net.apply(value_params, normalize(mb["obs"]))  # [M, T]
        v_fixed = jax.lax.stop_gradient(v)
        bootstrap = jax.lax.stop_gradient(value_net.apply(value_params, normalize(mb["last_next_obs"])))  # [M]
        truncated = mb["done"] * mb["discount"] > 0  # ended by the time limit, not a termination
        next_values = jnp.where(truncated, mb["truncation_value"],
                                jnp.concatenate([v_fixed[:, 1:], bootstrap[:, None]], axis=1))
        gae_mt = jax.vmap(losses.lambda_return_advantage, in_axes=(0, 0, 0, 0, 0, None, None))
        adv, target = gae_mt(mb["reward"], v_fixed, next_values, mb["discount"], mb["done"], cfg.gamma, cfg.gae_lambda)
        flat_mt = lambda x: x.reshape((-1,) + x.shape[2:])
        keep = ("obs", "raw_action", "log_prob")
        rows = {**{k: flat_mt(mb[k]) for k in keep}, "advantage": flat_mt(adv), "target": flat_mt(target)}
        return flat_mt(v), rows

    def loss_fn(params, normalizer, mb, key):
        """mb: dict of [M, T, ...] unrolls (obs, raw_action, log_prob, reward, discount, done,
        truncation_value) and last_next_obs [M, obs]."""
        net_params, value_params = params
        v, mb = minibatch_gae(value_params, normalizer, mb)
        policy = PolicyParams(normalizer=normalizer, network=net_params)
        mean, log_std = network.distribution(policy, mb["obs"])
        log_prob = tanh_gaussian_log_prob(mb["raw_action"], mean, log_std)
        adv = mb["advantage"]
        if cfg.normalize_advantages:
            adv = losses.normalize_advantages(adv)
        pi_loss = jnp.mean(jax.vmap(losses.ppo_clip_loss, in_axes=(0, 0, 0, None))(log_prob, mb["log_prob"], adv, cfg.clip_epsilon))
        v_loss = 0.5 * cfg.vf_coef * jnp.mean(jnp.square(v - mb["target"]))
        entropy = jnp.mean(tanh_gaussian_entropy(mean, log_std, key))
        total = pi_loss + v_loss - cfg.entropy_cost * entropy
        ratio = jnp.exp(log_prob - mb["log_prob"])
        return total, {
            "train/policy_loss": pi_loss,
            "train/value_loss": v_loss,
            "train/entropy": entropy,
            "train/clip_fraction": jnp.mean(jnp.abs(ratio - 1.0) > cfg.clip_epsilon),
            "train/approx_kl": jnp.mean(mb["log_prob"] - log_prob),
            "train/value": jnp.mean(v),
        }

    def step_with_samples(state: PPOState) -> tuple[PPOState, dict, LearnerSamples]:
        key, k_collect, k_sgd = jax.random.split(state.key, 3)
        # refresh: the pool's pending resets are redrawn here, once per step, not per env step.
        env_state, data, ep_metrics = collect(state.policy, env.refresh(state.env_state), k_collect)
        flat = lambda x: x.reshape((batch,) + x.shape[3:])
        if reward_fn is None:
            reward = data.reward
        else:
            actions = jnp.tanh(data.raw_action)
            reward = reward_fn(state.reward_params, flat(data.obs), flat(actions), flat(data.next_obs))
            chex.assert_shape(reward, (batch,))
            reward = reward.reshape(data.reward.shape)
        reward = cfg.reward_scale * reward

        # The batch enters the observation statistics before SGD, as Brax does.
        normalizer = state.policy.normalizer
        if cfg.normalize_observations:
            normalizer = running_statistics.update(normalizer, data.obs)
        norm = lambda x: running_statistics.normalize(x, normalizer)
        # Whole unrolls [U * B, T, ...]; GAE inside every minibatch.
        seq = lambda x: jnp.swapaxes(x, 1, 2).reshape((sequences, cfg.unroll_length) + x.shape[3:])
        # V(s') at time-limit truncations (see minibatch_gae), from the rollout's value net.
        truncation_value = value_net.apply(state.value, norm(data.next_obs)) * data.done * data.discount
        sgd_data = {"obs": seq(data.obs), "last_next_obs": seq(data.next_obs)[:, -1],
                    "raw_action": seq(data.raw_action), "log_prob": seq(data.log_prob), "reward": seq(reward),
                    "discount": seq(data.discount), "done": seq(data.done), "truncation_value": seq(truncation_value)}
        rows, per_mb = sequences, sequences // cfg.num_minibatches

        def minibatch_step(carry, mb_and_key):
            params, opt_state = carry
            mb, k = mb_and_key
            (_, metrics), grads = jax.value_and_grad(loss_fn, has_aux=True)(params, normalizer, mb, k)
            upd, opt_state = opt.update(grads, opt_state, params)
            return (optax.apply_updates(params, upd), opt_state), metrics

        def epoch(carry, k):
            k_perm, k_mb = jax.random.split(k)
            perm = jax.random.permutation(k_perm, rows)
            shuffled = jax.tree_util.tree_map(
                lambda x: jnp.take(x, perm, axis=0).reshape((cfg.num_minibatches, per_mb) + x.shape[1:]), sgd_data
            )
            return jax.lax.scan(minibatch_step, carry, (shuffled, jax.random.split(k_mb, cfg.num_minibatches)))

        (params, opt_state), metrics = jax.lax.scan(
            epoch, ((state.policy.network, state.value), state.opt), jax.random.split(k_sgd, cfg.num_updates_per_batch)
        )
        metrics = jax.tree_util.tree_map(jnp.mean, metrics)
        env_steps = state.env_steps + batch
        metrics = {**metrics, **ep_metrics, "train/env_steps": env_steps, "train/reward": jnp.mean(reward)}
        new = state.replace(
            policy=PolicyParams(normalizer=normalizer, network=params[0]),
            value=params[1],
            opt=opt_state,
            env_state=env_state,
            key=key,
            env_steps=env_steps,
            updates=state.updates + updates_per_step,
        )
        learner = lambda x: x[:, :, num_envs - learner_envs:].reshape((-1,) + x.shape[3:])
        return new, metrics, LearnerSamples(obs=learner(data.obs), action=learner(jnp.tanh(data.raw_action)))

    def step(state: PPOState) -> tuple[PPOState, dict]:
        return step_with_samples(state)[:2]

    return Agent(init=jax.jit(init), step=step, step_with_samples=step_with_samples, network=network,
                 policy=lambda s: s.policy, config=cfg)
