"""Soak test: resident memory of the IRL loop over many iterations (not part of CI).

Runs what `python -m guitar_jax.run` runs per evaluation period (a jitted chunk of outer IRL
iterations, the finiteness check, the evaluator, a metrics row, an orbax checkpoint) again and
again, and records the process's resident set size (VmRSS of /proc/self/status) after each. The
first iterations grow (compiles, allocator pools); a leak shows as a slope over the second half,
which is fitted by least squares and reported in MB per iteration and MB per hour.

    python benchmarks/soak.py [--env pointmass] [--algo mm] [--minutes 5] [--iterations 1000]
                              [--set KEY=VALUE ...] [--no-checkpoints] [--out FILE]

Writes benchmarks/results/soak-<date>.json.
"""

import argparse
import datetime
import json
import resource
import shutil
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from guitar_jax import checkpoint
from guitar_jax import run as run_lib
from guitar_jax.config import load_config, parse_sets

try:
    from benchmarks.common import RESULTS, machine
except ImportError:  # run as a script
    from common import RESULTS, machine

# The small pointmass problem of the tests, with a long schedule so no learning rate reaches its end.
DEFAULT_SETS = {"num_envs": "64", "disc_every": "10240", "eval_every": "20480", "eval_episodes": "16",
                "disc.batch_size": "512", "bc.steps": "2000", "total_env_steps": "100000000"}


def rss_mb() -> float:
    """Resident set size now (VmRSS), in MiB; falls back to the peak (ru_maxrss) off Linux."""
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def slope(x, y) -> float:
    """Least-squares slope of y over x."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if x.size < 2:
        return float("nan")
    return float(np.polyfit(x, y, 1)[0])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="pointmass")
    p.add_argument("--algo", default="mm")
    p.add_argument("--preset", default="cpu")
    p.add_argument("--minutes", type=float, default=5.0, help="stop after this long (compiles included)")
    p.add_argument("--iterations", type=int, default=1000, help="at most this many evaluation periods")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="config overrides")
    p.add_argument("--no-checkpoints", action="store_true", help="skip the orbax saves (to tell leaks apart)")
    p.add_argument("--out", type=Path, default=None, help="result file (default benchmarks/results/soak-<date>.json)")
    args = p.parse_args(argv)

    t_start = time.time()
    sets = {**(DEFAULT_SETS if args.env == "pointmass" else {}), **parse_sets(args.set)}
    cfg = load_config(args.algo, args.env, args.preset, sets)
    rss_start = rss_mb()
    exp, algo, init, chunk, evaluator, per_eval = run_lib._program(cfg)
    _, _, k_init, k_eval = jax.random.split(jax.random.key(cfg.seed), 4)
    states = init(jax.random.split(k_init, cfg.seeds))
    work = Path(tempfile.mkdtemp(prefix="guitar_soak-"))
    ckpt_dir = work / "checkpoints"
    steps_per_period = per_eval * algo.env_steps_per_iteration
    print(f"soak: {cfg.algo} on {cfg.env}, {per_eval} outer iterations ({steps_per_period} env steps) per period, "
          f"for {args.minutes} min; RSS before setup {rss_start:.0f} MiB", flush=True)
    print(f"{'period':>6} {'env steps':>11} {'RSS MiB':>9} {'dRSS':>7} {'s':>6} {'return':>8}", flush=True)
    table = []
    try:
        for i in range(args.iterations):
            t0 = time.time()
            states, metrics = chunk(states)
            policies = jax.vmap(algo.policy)(states)
            run_lib.check_finite(metrics, (policies, states.disc.params), i * per_eval, ckpt_dir)
            ev = evaluator(policies, jax.random.split(jax.random.fold_in(k_eval, i), cfg.seeds))
            jax.block_until_ready(ev)
            row = {k: float(np.nanmean(np.asarray(v))) for k, v in metrics.items()}
            row["eval/return"] = float(np.mean(ev["eval/return"]))
            with open(work / "metrics.jsonl", "a") as f:
                f.write(json.dumps(row) + "\n")
            if not args.no_checkpoints:
                saved = checkpoint.save(ckpt_dir, i + 1, states)
                for old in ckpt_dir.glob("step_*"):  # keep the disk flat: only the newest checkpoint
                    if old != saved:
                        shutil.rmtree(old)
            mem = rss_mb()
            entry = {"period": i + 1, "env_steps": int(np.asarray(states.solver.env_steps)[0]), "rss_mb": round(mem, 1),
                     "seconds": round(time.time() - t0, 2), "wall_s": round(time.time() - t_start, 1),
                     "eval_return": round(row["eval/return"], 2)}
            table.append(entry)
            prev = table[-2]["rss_mb"] if len(table) > 1 else mem
            print(f"{entry['period']:>6} {entry['env_steps']:>11} {mem:>9.1f} {mem - prev:>+7.1f} "
                  f"{entry['seconds']:>6.1f} {entry['eval_return']:>8.2f}", flush=True)
            if time.time() - t_start > args.minutes * 60:
                break
    finally:
        shutil.rmtree(work, ignore_errors=True)

    n = len(table)
    half = table[n // 2:]
    x = [e["period"] for e in half]
    y = [e["rss_mb"] for e in half]
    per_period = slope(x, y)
    period_s = float(np.median([e["seconds"] for e in half])) if half else float("nan")
    growth = y[-1] - y[0] if half else float("nan")
    # "grows" when the fitted second-half trend would add more than 1% of the RSS per hour of
    # running, and the second half actually rose (noise of the allocator is a few MiB either way).
    per_hour = per_period * 3600 / period_s if period_s > 0 else float("nan")
    grows = bool(half) and per_hour > 0.01 * y[-1] and growth > 0
    summary = {
        "env": cfg.env, "algo": cfg.algo, "solver": cfg.solver, "num_envs": cfg.num_envs, "seeds": cfg.seeds,
        "periods": n, "env_steps_per_period": steps_per_period, "outer_iterations_per_period": per_eval,
        "rss_before_setup_mb": round(rss_start, 1), "rss_after_first_mb": table[0]["rss_mb"] if table else None,
        "rss_last_mb": table[-1]["rss_mb"] if table else None,
        "rss_peak_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, 1),
        "second_half_periods": len(half), "second_half_growth_mb": round(growth, 2),
        "second_half_slope_mb_per_period": round(per_period, 4), "second_half_slope_mb_per_hour": round(per_hour, 2),
        "median_period_s": round(period_s, 2), "memory_grows": grows, "wall_clock_s": round(time.time() - t_start, 1),
    }
    print(f"\nsecond half ({len(half)} periods): RSS {y[0] if y else 0:.1f} -> {y[-1] if y else 0:.1f} MiB, "
          f"slope {per_period:+.3f} MiB/period = {per_hour:+.1f} MiB/hour -> "
          f"{'GROWS' if grows else 'flat (no growth beyond noise)'}")
    stamp = datetime.date.today().isoformat()
    out = args.out or RESULTS / f"soak-{stamp}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    payload = {"benchmark": "soak", "machine": machine(), "date": stamp, "jax": jax.__version__,
               "config": {k: v for k, v in sets.items()}, "checkpoints": not args.no_checkpoints,
               "summary": summary, "table": table}
    out.write_text(json.dumps(payload, indent=2))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
