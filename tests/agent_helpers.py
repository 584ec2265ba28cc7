"""Shared pieces of the SAC and PPO tests: deterministic evaluation and a pointmass reward_fn."""

import jax
import jax.numpy as jnp

from guitar_jax.envs.wrapper import TrainEnv


def pointmass_reward(params, obs, action, next_obs):
    """The pointmass env reward recomputed from (s, a, s'), scaled and shifted by params.

    next_obs[:, 4:6] is goal - position after the step, so with scale 1 and shift 0 this equals
    the env's reward -|goal - position| - 0.01 |a|^2. Shapes [N, 6], [N, 2], [N, 6] -> [N].
    """
    env_reward = -jnp.linalg.norm(next_obs[:, 4:6], axis=-1) - 0.01 * jnp.sum(jnp.square(action), axis=-1)
    return params["scale"] * env_reward + params["shift"]


def make_evaluator(env, network, num_envs=32):
    """jitted (policy_params, key) -> mean undiscounted return of the deterministic policy."""
    ev = TrainEnv(env, num_envs=num_envs)

    def evaluate(policy, key):
        def body(s, _):
            s2 = ev.step(s, network.mode(policy, s.obs))
            return s2, s2.reward

        _, rewards = jax.lax.scan(body, ev.reset(key), None, length=env.episode_length)
        return rewards.sum(0).mean()

    return jax.jit(evaluate)


def random_return(env, key, num_envs=32):
    """Mean return of uniform random actions in [-1, 1]."""
    ev = TrainEnv(env, num_envs=num_envs)

    def run(key):
        def body(s, k):
            s2 = ev.step(s, jax.random.uniform(k, (num_envs, env.action_size), minval=-1.0, maxval=1.0))
            return s2, s2.reward

        k0, k1 = jax.random.split(key)
        _, rewards = jax.lax.scan(body, ev.reset(k0), jax.random.split(k1, env.episode_length))
        return rewards.sum(0).mean()

    return float(jax.jit(run)(key))
