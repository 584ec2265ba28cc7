"""Seconds to fit the BC baselines' seeds: `bc.train` once per seed (the loop before 2026-12-24)
against `bc.train_seeds` (all seeds vmapped in one program), at the paper preset's BC config on
humanoid_long_thigh's sizes (obs 244, act 17) with synthetic data (the speed does not depend on
the values). Each is timed twice: the first call compiles, the second is the steady figure.

    python benchmarks/bc_seeds.py --steps 300000 --seeds 5      # one GPU, the paper's 300k steps
    python benchmarks/bc_seeds.py --steps 5000 --seeds 3        # a CPU
"""

import argparse
import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.agents import bc
from guitar_jax.config import load_config

try:
    from benchmarks.common import machine, write_result
except ImportError:  # run as a script
    from common import machine, write_result


def timed(fn, *args) -> float:
    t = time.perf_counter()
    jax.block_until_ready(fn(*args)[1])
    return time.perf_counter() - t


def measure(steps: int, seeds: int, rows: int = 100_000) -> dict:
    cfg = dataclasses.replace(load_config("bc", "humanoid_long_thigh", "paper").bc, steps=steps)
    k_obs, k_act = jax.random.split(jax.random.key(0))
    obs = np.asarray(jax.random.normal(k_obs, (rows, 244)))
    act = np.asarray(jnp.tanh(jax.random.normal(k_act, (rows, 17))))
    keys = jnp.stack([jax.random.fold_in(jax.random.key(1), s) for s in range(seeds)])
    loop_first = timed(bc.train, cfg, obs, act, keys[0])
    loop_steady = timed(bc.train, cfg, obs, act, keys[1])
    vmap_first = timed(bc.train_seeds, cfg, obs, act, keys)
    vmap_steady = timed(bc.train_seeds, cfg, obs, act, keys)
    row = {"steps": steps, "seeds": seeds, "batch_size": cfg.batch_size, "per_seed_first_s": loop_first,
           "per_seed_steady_s": loop_steady, "loop_all_seeds_s": loop_first + (seeds - 1) * loop_steady,
           "vmapped_first_s": vmap_first, "vmapped_steady_s": vmap_steady,
           "speedup_steady": seeds * loop_steady / vmap_steady}
    print(row, flush=True)
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=300_000)
    p.add_argument("--seeds", type=int, default=5)
    args = p.parse_args(argv)
    print(f"wrote {write_result('bc_seeds', measure(args.steps, args.seeds))} on {machine()}")


if __name__ == "__main__":
    main()
