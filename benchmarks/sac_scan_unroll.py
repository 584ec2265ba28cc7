"""The GUITAR loop's env steps/s with the SAC update's scan at 1 and 2 gradient steps per iteration.

`SACConfig.scan_unroll` (None: 2 up to 128 obs columns, else 1) was chosen from this: the loop of
guitar_loop.py (paper preset, UTD 1, synthetic expert and reset buffer) built at unroll 1 and 2,
all four budgets (x 1 and 3 solver calls) timed in alternation (`guitar_loop.compare_configs`);
each unroll's solver call and overhead come from its own pair of budgets and are projected to the
paper's 9,984 env steps per discriminator update.

    python benchmarks/sac_scan_unroll.py [--env ant] [--envs 16] [--repeats 8]
"""

import argparse

try:
    from benchmarks import guitar_loop as gl
    from benchmarks.common import write_result
except ImportError:  # run as a script
    import guitar_loop as gl
    from common import write_result

UNROLLS = (1, 2)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--repeats", type=int, default=8)
    args = p.parse_args(argv)
    variants = {f"unroll_{u}": {"sac.scan_unroll": u} for u in UNROLLS}
    out, builds = gl.compare_configs(args.env, args.envs, args.repeats, variants)
    ratio = out["unroll_2"]["env_steps_per_s"] / out["unroll_1"]["env_steps_per_s"]
    print(f"unroll 2 / unroll 1: {ratio:.3f}")
    path = write_result(f"sac_scan_unroll-{args.env}", {
        "command": f"python benchmarks/sac_scan_unroll.py --env {args.env} --envs {args.envs} --repeats {args.repeats}",
        "num_envs": args.envs, "unroll2_over_unroll1": ratio, **out,
        "times_s": {name: [b["times_s"] for b in bs] for name, bs in builds.items()}})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
