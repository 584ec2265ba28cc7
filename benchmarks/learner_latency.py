"""Latency of the IRL loop's learner episodes (`algo.learner_rollout`): H sequential env steps.

On a GPU the GUITAR loop with PPO spends most of its per-iteration overhead here (4 learner
episodes of 1,000 steps each, batched, so 1,000 sequential steps; guitar_ppo.py measured 1.67 s
per iteration on an H200). The time does not shrink with the env batch: it is the latency of one
MJX step (5 substeps, each a Newton solve with its line-search while loops) times H. This script
times it alone, and a physics-only scan of the same steps (zero actions), so that XLA
settings (XLA_FLAGS, e.g. command buffers for while loops) can be compared one process each:

    python benchmarks/learner_latency.py [--env ant] [--label default] [--out FILE.jsonl]
"""

import argparse
import json
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import guitar_jax as gj
from guitar_jax.config import load_config
from guitar_jax.envs.wrapper import TrainEnv

try:
    from benchmarks.guitar_loop import synthetic_expert
except ImportError:  # run as a script
    from guitar_loop import synthetic_expert


def fastest(fn, *args, rounds: int) -> tuple[float, float]:
    """(first call incl. compile, fastest of `rounds` later calls) in seconds."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    first = time.perf_counter() - t0
    best = float("inf")
    for _ in range(rounds):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - t0)
    return first, best


def physics_scan(venv: TrainEnv, steps: int):
    def run(state):
        zero = jnp.zeros((venv.num_envs, venv.action_size))
        state, _ = jax.lax.scan(lambda s, _: (venv.step(s, zero), None), state, None, length=steps)
        return state.obs
    return jax.jit(run)


def measure(env_name: str, rounds: int = 5) -> dict:
    env = gj.make_env(env_name)
    cfg = load_config("guitar", env=env_name, overrides={"solver": "ppo", "num_envs": 64})
    algo = gj.irl.make(cfg, env, expert=synthetic_expert(env))
    policy = algo.policy(algo.init(jax.random.key(0)))
    rollout = jax.jit(algo.learner_rollout)
    first, best = fastest(rollout, policy, jax.random.key(1), rounds=rounds)
    horizon, n = env.episode_length, cfg.learner_trajectories
    row = {"env": env_name, "device": jax.devices()[0].device_kind, "jax": jax.__version__,
           "xla_flags": os.environ.get("XLA_FLAGS", ""), "learner_trajectories": n, "horizon": horizon,
           "learner_rollout_s": best, "learner_rollout_first_s": first,
           "ms_per_env_step": 1e3 * best / horizon}
    venv = TrainEnv(env, n)
    state = venv.reset(jax.random.key(2))
    _, row["physics_scan_s"] = fastest(physics_scan(venv, horizon), state, rounds=rounds)
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--label", default="default", help="name of the XLA setting under test")
    p.add_argument("--out", help="append the row as one JSON line to this file")
    args = p.parse_args(argv)
    row = dict(label=args.label, **measure(args.env, args.rounds))
    print(json.dumps(row), flush=True)
    if args.out:
        with open(args.out, "a") as f:
            f.write(json.dumps(row) + "\n")
    return 0 if np.isfinite(row["learner_rollout_s"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
