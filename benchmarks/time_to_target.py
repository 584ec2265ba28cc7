"""Wall-clock for an IRL run to reach a fraction of pi*'s ground-truth return (issue: 90% on ant_long_legs).

Runs `python -m guitar_jax.run` in this process with the given arguments, then reads its run
folder: references.json (pi*'s return and the random policy's, measured by the run itself on the
learner env) and metrics.jsonl (one row per evaluation with `time/wall_s`, seconds since the
run started, compiles included; the summary's references_s says how many of them went to the
references, which the report also subtracts). Reports the first evaluation whose mean return over seeds
reaches `random + frac * (pi* - random)` (`--normalised`, the default) or `frac * pi*`
(`--plain`), with its env steps and wall-clock; "not reached" when no evaluation does.

    python benchmarks/time_to_target.py [--frac 0.9] -- --env ant_long_legs --algo guitar --preset paper \
        --set solver=ppo --set num_envs=4096 --steps 50000000 --out runs/ttt
    python benchmarks/time_to_target.py -- --resume runs/ttt/<run folder> --time-budget 480  # goes on

Writes benchmarks/results/time_to_target-<machine>-<date>.json (the run's summary, the target,
the curve and the crossing).
"""

import argparse
import json
import sys
from pathlib import Path

try:
    from benchmarks.common import write_result
except ImportError:  # run as a script
    from common import write_result


def crossing(rows: list, target: float) -> dict | None:
    """The first metrics row whose eval/return reaches target, or None."""
    for row in rows:
        if row.get("eval/return", float("-inf")) >= target:
            return {"env_steps": row["train/env_steps"], "wall_s": row["time/wall_s"], "return": row["eval/return"]}
    return None


def target_of(references: dict, frac: float, normalised: bool) -> float:
    star = references.get("pi*")
    if star is None:
        raise SystemExit("error: the run has no pi* reference (references.json lacks 'pi*'); pick an env whose "
                         "configs/envs.toml entry names a realizable_policy")
    if not normalised:
        return frac * star
    return references["random"] + frac * (star - references["random"])


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    run_args = argv[argv.index("--") + 1:] if "--" in argv else []
    own = argv[:argv.index("--")] if "--" in argv else argv
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--frac", type=float, default=0.9)
    p.add_argument("--plain", action="store_true", help="target frac * pi* instead of random + frac * (pi* - random)")
    args = p.parse_args(own)
    if not run_args:
        p.error("give the guitar_jax.run arguments after --")

    from guitar_jax import run as run_lib

    out = Path(run_args[run_args.index("--out") + 1]) if "--out" in run_args else Path("runs")
    before = set(out.glob("*")) if out.exists() else set()
    code = run_lib.main(run_args + ["--no-progress"])
    if "--resume" in run_args:  # a run stopped by its --time-budget, continued: its clock goes on
        run_dir = Path(run_args[run_args.index("--resume") + 1])
    else:
        made = sorted(set(out.glob("*")) - before, key=lambda d: d.stat().st_mtime)
        run_dir = made[-1] if made else None
    if code != 0 or run_dir is None:
        print(f"error: the run failed (exit {code}); nothing to measure", file=sys.stderr)
        return code or 1
    references = json.loads((run_dir / "references.json").read_text())
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines() if line.strip()]
    summary = json.loads((run_dir / "summary.json").read_text())
    target = target_of(references, args.frac, not args.plain)
    hit = crossing(rows, target)
    ref_s = summary.get("references_s", 0.0)
    if hit:
        hit["wall_s_after_references"] = hit["wall_s"] - ref_s
    result = {"command": "python benchmarks/time_to_target.py " + " ".join(argv), "run_dir": str(run_dir),
              "frac": args.frac, "normalised": not args.plain, "target_return": target, "references": references,
              "reached": hit, "summary": summary,
              "curve": [(r["train/env_steps"], r["time/wall_s"], r["eval/return"]) for r in rows]}
    path = write_result("time_to_target", result)
    if hit:
        print(f"reached {target:.1f} ({args.frac:.0%} of pi* {references['pi*']:.1f}) after {hit['wall_s']:.0f} s "
              f"({hit['wall_s_after_references']:.0f} s after the {ref_s:.0f} s of reference evaluations and BC fit), "
              f"{hit['env_steps']:,} env steps (return {hit['return']:.1f}) on {summary['device']}; wrote {path}")
    else:
        best = max((r["eval/return"] for r in rows), default=float("nan"))
        print(f"not reached: target {target:.1f}, best {best:.1f} in {summary['wall_clock_s']:.0f} s; wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
