"""Physics substeps/s of native MuJoCo (`mujoco.rollout.rollout`, C threads) on an env's own model.

The physical limit of a CPU for our envs: the same `MjModel` that MJX runs (`env.mj_model`,
solver settings included), `batch` independent rollouts from start states under random controls,
spread over `threads` MuJoCo threads with one `MjData` each. Counted per physics substep, so it
compares with `env_throughput.measure`'s wrapped and raw MJX figures x substeps.

    python benchmarks/native_rollout.py [--envs ant humanoid] [--batch 256] [--substeps 500] [--threads 2]
"""

import argparse
import time

import jax
import mujoco
import numpy as np
from mujoco import rollout

import guitar_jax as gj


def start_states(env, batch: int, seed: int = 0) -> np.ndarray:
    """[batch, nstate] full-physics states at draws of the env's start distribution."""
    m = env.mj_model
    qpos, qvel, _ = jax.device_get(jax.vmap(env.sample_start)(jax.random.split(jax.random.key(seed), batch)))
    d = mujoco.MjData(m)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    out = np.empty((batch, mujoco.mj_stateSize(m, spec)))
    for i in range(batch):
        d.qpos[:], d.qvel[:] = qpos[i], qvel[i]
        mujoco.mj_forward(m, d)
        mujoco.mj_getState(m, d, out[i], spec)
    return out


def measure(env_name: str, batch: int, substeps: int, threads: int = 2, rounds: int = 3, chunk: int = 100,
            seed: int = 0) -> dict:
    """Best-of-`rounds` physics substeps/s of `batch` rollouts of `substeps` substeps on `threads` threads.

    Rollouts run `chunk` substeps per call (each chunk restarting from the last state), so the
    output arrays stay small at large batch.
    """
    env = gj.make_env(env_name)
    m = env.mj_model
    lo, hi = m.actuator_ctrlrange.T
    rng = np.random.default_rng(seed)
    state0 = start_states(env, batch, seed)
    datas = [mujoco.MjData(m) for _ in range(threads)]
    chunk = min(chunk, substeps)
    nchunks = max(1, substeps // chunk)
    controls = lo + (hi - lo) * rng.uniform(size=(nchunks, batch, chunk, m.nu))
    out = np.empty((batch, chunk, state0.shape[1]))
    sens = np.empty((batch, chunk, m.nsensordata))

    def run():
        state = state0
        for c in range(nchunks):
            rollout.rollout(m, datas, state, controls[c], state=out, sensordata=sens, persistent_pool=threads > 1)
            state = out[:, -1].copy()
        return state

    run()  # warm-up: thread pool, page faults
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        final = run()
        best = min(best, time.perf_counter() - t0)
    if threads > 1:
        rollout.shutdown_persistent_pool()
    done = nchunks * chunk
    return {
        "env": env_name, "batch": batch, "threads": threads, "physics_substeps": done, "substeps_per_env_step": env.n_substeps,
        "native_physics_steps_per_s": batch * done / best,
        "native_env_steps_per_s": batch * done / best / env.n_substeps,
        "finite": bool(np.isfinite(final).all()),
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", nargs="+", default=["ant", "humanoid"])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--substeps", type=int, default=500)
    p.add_argument("--threads", type=int, default=2)
    args = p.parse_args(argv)
    for name in args.envs:
        print(measure(name, args.batch, args.substeps, args.threads))


if __name__ == "__main__":
    main()
