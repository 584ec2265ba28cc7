"""GUITAR against its baselines on one setting: the main job run once per algorithm, side by side.

    python benchmarks/compare_algos.py --env humanoid_long_thigh --algos guitar mm --seeds 2
    python benchmarks/compare_algos.py --env pointmass --algos guitar mm filter bc bc_mix --seeds 4

Each algorithm runs as its own `python -m guitar_jax.run` process (the CLI users run, with its
defaults: the cpu preset unless --preset says otherwise), one after the other; the table takes each
run's `summary.json`: the learner's ground-truth return at the last evaluation (each seed's mean
over its evaluation episodes; their mean and standard error across seeds) beside the expert, pi*,
BC and random references.
Writes benchmarks/results/compare_algos-<env>-<machine>-<date>.json and prints a markdown table.
An algorithm the CLI refuses for the setting (FILTER where the expert's body differs from the
learner's) is reported with the CLI's error line instead of a return.
"""

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

try:
    from benchmarks.common import machine as machine_name
except ImportError:  # run as a script
    from common import machine as machine_name


def _parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="humanoid_long_thigh")
    p.add_argument("--algos", nargs="+", default=["guitar", "mm"])
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--preset", default=None, help="the CLI's --preset (default: the CLI's, cpu)")
    p.add_argument("--steps", type=int, default=None, help="the CLI's --steps (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="passed to every run")
    p.add_argument("--runs", type=Path, default=None, help="parent folder of the run folders (default: a temp dir)")
    p.add_argument("--out", type=Path, default=None, help="JSON path (default benchmarks/results/compare_algos-...)")
    return p.parse_args(argv)


def run_one(args, algo: str, runs: Path) -> dict:
    out = runs / algo
    cmd = [sys.executable, "-m", "guitar_jax.run", "--env", args.env, "--algo", algo, "--seeds", str(args.seeds),
           "--out", str(out), "--no-progress"]
    if args.preset:
        cmd += ["--preset", args.preset]
    if args.steps:
        cmd += ["--steps", str(args.steps)]
    for kv in args.set:
        cmd += ["--set", kv]
    command = " ".join(cmd[1:])
    print("$", command, flush=True)
    t0 = time.time()
    # stderr (the CLI's stage lines, evaluation logs, an error) is shown as it comes and kept.
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines = []
    for line in proc.stderr:
        sys.stderr.write(line)
        lines.append(line.rstrip("\n"))
    returncode = proc.wait()
    wall = time.time() - t0
    summaries = sorted(out.glob("*/summary.json"))
    if returncode != 0 or not summaries:
        error = next((line for line in lines if line.startswith("error:")), f"rc {returncode}")
        return {"algo": algo, "error": error, "wall_s": wall, "command": command}
    summary = json.loads(summaries[-1].read_text())
    return {**summary, "wall_s": wall, "command": command}


def fmt(x, digits=1):
    return "" if x is None else f"{x:,.{digits}f}"


def table(rows: list[dict]) -> str:
    lines = ["| algo | learner return (mean +- s.e. over seeds) | env steps per seed | expert | pi* | BC(pi_E) | random | wall-clock |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['algo']} | refused: {r['error']} | | | | | | {r['wall_s']:.0f} s |")
            continue
        ret = f"{fmt(r['learner_return_mean'])} +- {fmt(r['learner_return_se'])}"
        lines.append(f"| {r['algo']} | {ret} | {r['env_steps']:,} | {fmt(r['expert_return'])} | "
                     f"{fmt(r['pi_star_return'])} | {fmt(r['bc_return'])} | {fmt(r['random_return'])} | "
                     f"{r['wall_s']:.0f} s |")
    return "\n".join(lines)


def main(argv=None):
    args = _parse(argv)
    runs = args.runs or Path(tempfile.mkdtemp(prefix="compare_algos-"))
    rows = [run_one(args, algo, runs) for algo in args.algos]
    date, machine = datetime.date.today().isoformat(), machine_name()
    out = args.out or Path(__file__).parent / "results" / f"compare_algos-{args.env}-{machine}-{date}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"env": args.env, "seeds": args.seeds, "date": date, "machine": machine,
                               "argv": sys.argv[1:], "rows": rows}, indent=2))
    print(table(rows))
    print(f"wrote {out}; run folders under {runs}")


if __name__ == "__main__":
    main()
