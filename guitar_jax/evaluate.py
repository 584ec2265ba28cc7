"""Ground-truth evaluation from the start distribution, and statistics over seeds (IQM, s.e.)."""

import functools
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.agents.policy import PolicyNetwork, PolicyParams


@functools.lru_cache(maxsize=64)
def make_evaluator(env, network: PolicyNetwork | None, num_episodes: int, deterministic: bool = True
                   ) -> Callable[[PolicyParams | None, jax.Array], dict]:
    """A jitted `evaluate(params, key) -> {"eval/return": [], "eval/returns": [E], ...}`.

    Runs `num_episodes` episodes of `env.episode_length` steps from the start distribution in
    parallel, counting reward until each episode's first `done`. `network=None` evaluates the
    uniform random policy (params ignored). Params are an argument, so one compile serves every
    policy of the same network shape (the learner, the expert and pi*); evaluators are memoised
    per (env, network, num_episodes, deterministic), so later runs in one process reuse the compile.
    """
    horizon = env.episode_length

    def evaluate(params, key):
        k_reset, k_run = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, num_episodes))
        x_start = state.pipeline_state.qpos[:, 0]

        def body(carry, k):
            state, alive, ret, length, success, x_end = carry
            if network is None:
                action = jax.random.uniform(k, (num_episodes, env.action_size), minval=-1.0, maxval=1.0)
            elif deterministic:
                action = network.mode(params, state.obs)
            else:
                action = network.sample(params, state.obs, k)[0]
            state = jax.vmap(env.step)(state, action)
            ret = ret + alive * state.reward
            length = length + alive
            success = jnp.maximum(success, alive * state.metrics.get("success", jnp.zeros_like(ret)))
            x_end = jnp.where(alive > 0, state.pipeline_state.qpos[:, 0], x_end)
            alive = alive * (1.0 - state.done)
            return (state, alive, ret, length, success, x_end), None

        zeros = jnp.zeros(num_episodes)
        init = (state, jnp.ones(num_episodes), zeros, zeros, zeros, x_start)
        (_, _, ret, length, success, x_end), _ = jax.lax.scan(body, init, jax.random.split(k_run, horizon))
        return {"eval/return": jnp.mean(ret), "eval/return_std": jnp.std(ret), "eval/returns": ret,
                "eval/episode_length": jnp.mean(length), "eval/lengths": length,
                "eval/success": jnp.mean(success), "eval/successes": success, "eval/x_distances": x_end - x_start}

    return jax.jit(evaluate)


def iqm(values) -> float:
    """Interquartile mean: the mean of the middle 50% (rliable), robust over few seeds."""
    v = np.sort(np.asarray(values, np.float64).ravel())
    n = v.size
    if n == 0:
        return float("nan")
    lo, hi = int(np.floor(0.25 * n)), int(np.ceil(0.75 * n))
    return float(v[lo:hi].mean()) if hi > lo else float(v.mean())


def standard_error(values) -> float:
    v = np.asarray(values, np.float64).ravel()
    return float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else 0.0
