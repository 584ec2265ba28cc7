"""Env steps/s of `TrainEnv` (auto-reset from a reset buffer) vs raw `jit(vmap(mjx.step))`.

Both run inside `lax.scan` on the same model and batch with random actions; the ratio compares
physics substeps per second (wrapped env steps x substeps vs raw mjx.step calls), measured in
one run. The buffer holds states at uniformly drawn episode steps with alpha = 0.5, so resets
happen at the rate a GUITAR run sees.

    python benchmarks/env_throughput.py [--envs ant humanoid] [--batch 256] [--steps 100]
"""

import argparse

import jax
import numpy as np
from mujoco import mjx

import guitar_jax as gj
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ResetBuffer

try:
    from benchmarks.common import best_times, machine, write_result
except ImportError:  # run as a script
    from common import best_times, machine, write_result


def reset_buffer(env, n: int = 4096, seed: int = 0) -> ResetBuffer:
    """Start states at uniformly drawn episode steps t (so episodes end at varied times)."""
    keys = jax.random.split(jax.random.key(seed), n)
    qpos, qvel, goal = jax.vmap(env.sample_start)(keys)
    t = np.random.default_rng(seed).integers(0, env.episode_length, n)
    return ResetBuffer.create(env, qpos, qvel, t=t, goal=goal)


def wrapped_rollout(venv: TrainEnv, steps: int):
    def run(state, key):
        def body(carry, k):
            a = jax.random.uniform(k, (venv.num_envs, venv.action_size), minval=-1, maxval=1)
            return venv.step(carry, a), None
        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state
    return jax.jit(run)


def raw_rollout(env, batch: int, substeps: int):
    step = jax.vmap(lambda d: mjx.step(env.mjx_model, d))

    def run(data, key):
        def body(d, k):
            ctrl = jax.random.uniform(k, (batch, env.nu), minval=-1, maxval=1)
            return step(d.replace(ctrl=ctrl)), None
        data, _ = jax.lax.scan(body, data, jax.random.split(key, substeps))
        return data
    return jax.jit(run)


def measure(name: str, batch: int, steps: int, alpha: float = 0.5) -> dict:
    env = gj.make_env(name)
    venv = TrainEnv(env, batch, reset_buffer(env), alpha=alpha)
    state = jax.jit(venv.reset)(jax.random.key(0))
    wrapped = wrapped_rollout(venv, steps)
    substeps = steps * env.n_substeps
    raw = raw_rollout(env, batch, substeps)
    times = best_times({"wrapped": lambda: wrapped(state, jax.random.key(1)),
                        "raw": lambda: raw(state.pipeline_state, jax.random.key(1))})
    t_wrapped, t_raw = times["wrapped"], times["raw"]
    wrapped_env_sps = batch * steps / t_wrapped
    raw_physics_sps = batch * substeps / t_raw
    return {
        "env": name, "batch": batch, "env_steps": steps, "substeps": env.n_substeps, "alpha": alpha,
        "wrapped_env_steps_per_s": wrapped_env_sps,
        "wrapped_physics_steps_per_s": wrapped_env_sps * env.n_substeps,
        "raw_physics_steps_per_s": raw_physics_sps,
        "raw_env_steps_per_s": raw_physics_sps / env.n_substeps,
        "ratio": wrapped_env_sps * env.n_substeps / raw_physics_sps,
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["ant", "humanoid"])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100, help="env steps per timed rollout")
    args = parser.parse_args(argv)
    rows = [measure(name, args.batch, args.steps) for name in args.envs]
    print("| env | batch | wrapped env steps/s | raw MJX env steps/s | ratio (per substep) | machine |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['env']} | {r['batch']} | {r['wrapped_env_steps_per_s']:,.0f} | {r['raw_env_steps_per_s']:,.0f} "
              f"| {r['ratio']:.2f} | {machine()} |")
    path = write_result("env_throughput", {"command": "python benchmarks/env_throughput.py", "rows": rows})
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
