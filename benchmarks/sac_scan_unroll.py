"""The GUITAR loop's env steps/s with the SAC update's scan at 1 and 2 gradient steps per iteration.

`SACConfig.scan_unroll` (None: 2 up to 128 obs columns, else 1) was chosen from this: the loop of
guitar_loop.py (paper preset, UTD 1, synthetic expert and reset buffer) built four times, unroll
1 and 2 x 1 and 3 solver calls, all four budgets timed in alternation; each unroll's solver call
and overhead come from its own pair of budgets (guitar_loop.split_call_and_overhead) and are
projected to the paper's 9,984 env steps per discriminator update.

    python benchmarks/sac_scan_unroll.py [--env ant] [--envs 16] [--repeats 8]
"""

import argparse

import guitar_jax as gj

try:
    from benchmarks import guitar_loop as gl
    from benchmarks.common import write_result
    from benchmarks.env_throughput import reset_buffer
except ImportError:  # run as a script
    import guitar_loop as gl
    from common import write_result
    from env_throughput import reset_buffer

UNROLLS = (1, 2)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--envs", type=int, default=16)
    p.add_argument("--repeats", type=int, default=8)
    args = p.parse_args(argv)
    env = gj.make_env(args.env)
    expert, resets = gl.synthetic_expert(env), reset_buffer(env)
    builds = {(u, calls): gl.build(env, args.env, args.envs, calls, expert, resets, {"sac.scan_unroll": u})
              for u in UNROLLS for calls in (1, 3)}
    gl.time_alternating(list(builds.values()), args.repeats)
    rows = {}
    for u in UNROLLS:
        lo, hi = builds[(u, 1)], builds[(u, 3)]
        call_s, overhead_s = gl.split_call_and_overhead(lo, hi)
        rate = gl.project(args.envs, call_s, overhead_s)["env_steps_per_s"]
        rows[u] = {"solver_call_s": call_s, "overhead_s_per_iteration": overhead_s, "paper_env_steps_per_s": rate,
                   "times_s": {"1": lo["times_s"], "3": hi["times_s"]}}
        print(f"{args.env} N={args.envs} scan_unroll {u}: solver call {call_s:.3f} s, overhead {overhead_s:.3f} s "
              f"-> {rate:.1f} env steps/s at disc_every 9984", flush=True)
    ratio = rows[2]["paper_env_steps_per_s"] / rows[1]["paper_env_steps_per_s"]
    print(f"unroll 2 / unroll 1: {ratio:.3f}")
    path = write_result(f"sac_scan_unroll-{args.env}", {"env": args.env, "num_envs": args.envs,
                                                        "repeats": args.repeats, "unroll": rows,
                                                        "unroll2_over_unroll1": ratio})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
