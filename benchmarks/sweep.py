"""Env steps/s of a sweep (`gj.irl.make_sweep`): learners (algorithm x seed) in one program.

For each number of learners M, one jitted `sweep.step` (one outer IRL iteration of every member,
vmapped; states donated) is timed after a warm-up call; the median of `repeats` calls counts.
Aggregate env steps/s = M * env_steps_per_iteration / t, per learner = env_steps_per_iteration / t.
Members alternate GUITAR (reset buffer, alpha 0.5) and MM (start states), as a figure's sweep.
The time outside training is its own column: one evaluation of every member in one program
(`cfg.eval_episodes` episodes each, vmapped over members, as `compare.py` runs it) plus one
checkpoint of the members' learner states (a first, whole save and the incremental one after a
further iteration); per evaluation period it is set against that period's training time
(eval_every / env steps per iteration iterations).
A second row times a fixed sweep over 1, 2, 4, ... of the visible devices (sharded, the step
unchanged); on one device it is the M-learner row itself.

The config is the paper preset on humanoid_long_thigh (SAC at UTD 1 with gSDE; since 2026-12-23
one env x 64 steps, then 64 gradient steps, per call; the CPU results of 2026-12-23 were measured
in its former 16 envs x 4 layout) with sac.learning_starts 0 (every timed call takes its gradient
steps) and data-free inputs (synthetic expert (s, a), start states at random t as the buffer:
the loop's speed does not depend on the data's values). Departures, in every profile:
sac.buffer_size 100,000 (a 1M humanoid replay is ~3 GB a learner; 30 would not fit an H100).
On a CPU (`--small`, the default there): disc_every 640 (10 solver calls per discriminator update,
not 156) and learner_trajectories 1 (not 4), so that an iteration of 4 learners takes seconds on
2 cores; per-learner rates are then not the paper protocol's, only their trend against M is.

    python benchmarks/sweep.py --learners 1 2 4            # CPU (small)
    python benchmarks/sweep.py --learners 1 5 15 30 --no-small   # one GPU, paper sizes
    python -m benchmarks --only sweep [--gpu]
"""

import argparse
import json
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

import guitar_jax as gj
from guitar_jax import checkpoint
from guitar_jax.config import load_config, parse_sets
from guitar_jax.evaluate import make_evaluator

try:
    from benchmarks.common import machine, write_result
    from benchmarks.env_throughput import reset_buffer
    from benchmarks.guitar_loop import synthetic_expert
except ImportError:  # run as a script
    from common import machine, write_result
    from env_throughput import reset_buffer
    from guitar_loop import synthetic_expert

ENV = "humanoid_long_thigh"
PAPER_SIZES = {"sac.learning_starts": 0, "sac.buffer_size": 100_000}
CPU_SMALL = {"disc_every": 640, "learner_trajectories": 1}


def make_config(env_name: str, small: bool, extra: dict | None = None):
    overrides = {**PAPER_SIZES, **(CPU_SMALL if small else {}), **(extra or {})}
    return load_config("guitar", env=env_name, preset="paper", overrides=overrides)


def members(learners: int, buffer, alpha: float = 0.5):
    """GUITAR and MM alternating: (reset buffers, alphas) of `learners` members."""
    dists = [(buffer, alpha), (None, 0.0)]
    return [dists[i % 2][0] for i in range(learners)], [dists[i % 2][1] for i in range(learners)]


def build(cfg, env, expert, buffer, learners: int, devices) -> dict:
    resets, alphas = members(learners, buffer)
    sweep = gj.irl.make_sweep(cfg, env, expert, resets, alphas)
    t0 = time.perf_counter()
    states = gj.irl.init_sharded(sweep, jax.random.split(jax.random.key(0), learners), devices)
    step = gj.irl.jit_sharded(sweep.step, devices, donate_argnums=0).lower(states).compile()
    return {"step": step, "states": states, "compile_s": time.perf_counter() - t0, "sweep": sweep,
            "env_steps": sweep.env_steps_per_iteration}


def time_steps(b: dict, repeats: int, warmup: int = 1) -> list[float]:
    """Seconds of each call after `warmup` untimed calls (the step is compiled ahead in `build`)."""
    times = []
    for i in range(repeats + warmup):
        t = time.perf_counter()
        b["states"], metrics = b["step"](b["states"])
        jax.block_until_ready(b["states"])
        if i >= warmup:
            times.append(time.perf_counter() - t)
    b["finite"] = bool(np.all(np.isfinite(np.asarray(metrics["disc/loss"]))))
    return times


def time_outside_training(b: dict, cfg, env) -> dict:
    """Seconds of one evaluation of every member (one program) and of checkpointing their states."""
    sweep, members = b["sweep"], b["sweep"].members
    evaluator = jax.jit(jax.vmap(make_evaluator(env, sweep.network, cfg.eval_episodes)))
    keys = jax.random.split(jax.random.key(1), members)
    t = time.perf_counter()
    jax.block_until_ready(evaluator(sweep.policy(b["states"]), keys))
    eval_first = time.perf_counter() - t
    t = time.perf_counter()
    jax.block_until_ready(evaluator(sweep.policy(b["states"]), keys))
    eval_s = time.perf_counter() - t
    with tempfile.TemporaryDirectory() as folder:
        t = time.perf_counter()
        checkpoint.save(Path(folder), 1, b["states"].irl)
        whole = time.perf_counter() - t
        b["states"], _ = b["step"](b["states"])  # one more iteration: new replay rows to save
        jax.block_until_ready(b["states"])
        t = time.perf_counter()
        checkpoint.save(Path(folder), 2, b["states"].irl)
        incremental = time.perf_counter() - t
    return {"eval_s": eval_s, "eval_compile_and_run_s": eval_first, "eval_episodes": cfg.eval_episodes,
            "checkpoint_whole_s": whole, "checkpoint_incremental_s": incremental}


def measure_one(cfg, env, expert, buffer, learners: int, devices, repeats: int, warmup: int = 1,
                overhead: bool = True, log_to: Path | None = None) -> dict:
    print(f"[sweep] {learners} learner(s) on {len(devices)} device(s)", flush=True)
    b = build(cfg, env, expert, buffer, learners, devices)
    times = time_steps(b, repeats, warmup)
    t = float(np.median(times))
    row = {"learners": learners, "devices": len(devices), "iteration_s": t, "times_s": times, "warmup": warmup,
           "compile_s": b["compile_s"], "env_steps_per_iteration_per_learner": b["env_steps"],
           "aggregate_env_steps_per_s": learners * b["env_steps"] / t,
           "per_learner_env_steps_per_s": b["env_steps"] / t, "finite": b["finite"]}
    if overhead:
        row.update(time_outside_training(b, cfg, env))
        period = max(1, round(cfg.eval_every / b["env_steps"])) * t  # training seconds per evaluation period
        row["overhead_per_period_s"] = row["eval_s"] + row["checkpoint_incremental_s"] / cfg.checkpoint_every
        row["overhead_fraction"] = row["overhead_per_period_s"] / (period + row["overhead_per_period_s"])
    print(f"[sweep] {json.dumps({k: v for k, v in row.items() if k != 'times_s'})}", flush=True)
    if log_to is not None:  # one line per row as it is measured: a call cut short keeps what it did
        with open(log_to, "a") as f:
            f.write(json.dumps(row) + "\n")
    return row


def device_counts() -> list[int]:
    """1, 2, 4, ... up to the visible device count (and that count itself)."""
    n, out = len(jax.devices()), []
    d = 1
    while d < n:
        out.append(d)
        d *= 2
    return out + [n]


def measure(env_name: str = ENV, learners=(1, 2, 4), small: bool = True, repeats: int = 2, warmup: int = 1,
            log_to: Path | None = None, extra: dict | None = None) -> dict:
    cfg = make_config(env_name, small, extra)
    env = gj.make_env(env_name)
    expert, buffer = synthetic_expert(env), reset_buffer(env)
    one = jax.devices()[:1]
    rows = [measure_one(cfg, env, expert, buffer, m, one, repeats, warmup, log_to=log_to) for m in learners]
    fixed = max(learners)
    by_devices = []
    for d in device_counts():
        m = -(-fixed // d) * d  # the sweep rounded up to a multiple of the device count
        done = [r for r in rows if r["learners"] == m and r["devices"] == d]
        by_devices.append(done[0] if done else measure_one(cfg, env, expert, buffer, m, jax.devices()[:d], repeats,
                                                           warmup, overhead=False, log_to=log_to))
    return {"env": env_name, "small": small, "overrides": {**PAPER_SIZES, **(CPU_SMALL if small else {}), **(extra or {})},
            "num_envs": cfg.num_envs, "train_freq": cfg.sac.train_freq, "grad_steps": cfg.sac.grad_steps,
            "disc_every": cfg.disc_every, "learner_trajectories": cfg.learner_trajectories, "repeats": repeats,
            "eval_every": cfg.eval_every, "checkpoint_every": cfg.checkpoint_every,
            "by_learners": rows, "by_devices": by_devices}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default=ENV)
    p.add_argument("--learners", type=int, nargs="+", default=None, help="default: 1 2 4 on a CPU, 1 5 15 30 else")
    p.add_argument("--small", action=argparse.BooleanOptionalAction, default=None,
                   help="the CPU departures (disc_every 640, learner_trajectories 1); default on a CPU only")
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--warmup", type=int, default=1, help="untimed calls before the timed ones (the step is "
                   "compiled ahead, so 0 times the first call, with its allocations)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="a config override, e.g. the 16 x 4 layout: --set num_envs=16 --set sac.train_freq=4")
    p.add_argument("--log", type=Path, default=None, help="append each row to this JSON-lines file as it is measured")
    args = p.parse_args(argv)
    cpu = jax.default_backend() == "cpu"
    learners = args.learners or ([1, 2, 4] if cpu else [1, 5, 15, 30])
    res = measure(args.env, learners, cpu if args.small is None else args.small, args.repeats, args.warmup, args.log,
                  parse_sets(args.set))
    print(f"wrote {write_result('sweep', res)} on {machine()}")


if __name__ == "__main__":
    main()
