"""Ground-truth evaluation from the start distribution, and statistics over seeds (IQM, s.e.)."""

import functools
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.policy import PolicyNetwork, PolicyParams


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
    side_by_side = _side_by_side(env, (network,), num_episodes, deterministic)
    return jax.jit(lambda params, key: side_by_side((params,), key[None])[0])


@functools.lru_cache(maxsize=64)
def make_joint_evaluator(env, networks: tuple, num_episodes: int, deterministic: bool = True
                         ) -> Callable[[tuple, jax.Array], tuple[dict, ...]]:
    """A jitted `evaluate(params: tuple, keys: [P]) -> tuple of P metric dicts` for P policies at once.

    Policy i's episodes are those of `make_evaluator(env, networks[i], num_episodes)(params[i],
    keys[i])`, but the P * num_episodes episodes run as one env batch: one program with one MJX
    rollout compiles instead of one per network shape (the run's reference returns: random,
    expert, pi* and BC; 47 s against 83 s on humanoid_long_thigh, 2 CPU cores: docs/benchmark-notes.md).
    The two programs round floats alike on the pointmass (equal
    figures, tests/test_evaluate.py); on a body as chaotic as the humanoid a last-bit difference
    can grow over 1,000 steps into a fall in one and not the other, so there the episodes agree
    in distribution, not one by one.
    """
    return jax.jit(_side_by_side(env, tuple(networks), num_episodes, deterministic))


def _side_by_side(env, networks: tuple, num_episodes: int, deterministic: bool):
    """The evaluation of len(networks) policies, each on its own num_episodes envs of one batch."""
    horizon, n, count = env.episode_length, num_episodes, len(networks)

    def act(network, params, obs, k):
        if network is None:
            return jax.random.uniform(k, (n, env.action_size), minval=-1.0, maxval=1.0)
        if deterministic:
            return network.mode(params, obs)
        return network.sample(params, obs, k)[0]

    def evaluate(params, keys):
        splits = jax.vmap(jax.random.split)(keys)  # [P, 2]: as make_evaluator splits its one key
        k_reset, k_run = splits[:, 0], splits[:, 1]
        reset_keys = jax.vmap(lambda k: jax.random.split(k, n))(k_reset).reshape(count * n)
        state = jax.vmap(env.reset)(reset_keys)
        x_start = state.pipeline_state.qpos[:, 0]

        def body(carry, ks):  # ks: [P] this step's key per policy
            state, alive, ret, length, success, x_end = carry
            obs = state.obs.reshape((count, n, -1))
            action = jnp.concatenate([act(networks[i], params[i], obs[i], ks[i]) for i in range(count)])
            state = jax.vmap(env.step)(state, action)
            # where, not alive * x: an ended episode's physics goes on, and a body that fell can
            # diverge to NaN over the steps left (0 * NaN = NaN would spoil the finished return).
            live = alive > 0
            ret = ret + jnp.where(live, state.reward, 0.0)
            length = length + alive
            success = jnp.maximum(success, jnp.where(live, state.metrics.get("success", jnp.zeros_like(ret)), 0.0))
            x_end = jnp.where(alive > 0, state.pipeline_state.qpos[:, 0], x_end)
            alive = alive * (state.done == 0)  # a NaN done (diverged physics) ends the episode too
            return (state, alive, ret, length, success, x_end), None

        step_keys = jax.vmap(lambda k: jax.random.split(k, horizon), out_axes=1)(k_run)  # [H, P]
        zeros = jnp.zeros(count * n)
        init = (state, jnp.ones(count * n), zeros, zeros, zeros, x_start)
        (_, _, ret, length, success, x_end), _ = jax.lax.scan(body, init, step_keys)

        def figures(i):
            part = slice(i * n, (i + 1) * n)
            r, l, s, dx = ret[part], length[part], success[part], (x_end - x_start)[part]
            return {"eval/return": jnp.mean(r), "eval/return_std": jnp.std(r), "eval/returns": r,
                    "eval/episode_length": jnp.mean(l), "eval/lengths": l,
                    "eval/success": jnp.mean(s), "eval/successes": s, "eval/x_distances": dx}

        return tuple(figures(i) for i in range(count))

    return evaluate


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
