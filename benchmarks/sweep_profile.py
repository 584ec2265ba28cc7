"""Where one sweep iteration's time goes: the device ops of `sweep.step`, from a profiler trace.

The paper preset's sweep is latency-bound (benchmarks/sweep.py: 10 learners cost 1.1-1.5x one),
so its speed is set by how many device ops one iteration runs and how long each takes, not by
FLOPs. This traces one iteration (after a warm-up call), reads the trace's device events (GPU
kernels and copies; on a CPU the XLA client thread's ops) and reports: ops per iteration and per
gradient step, the device's busy time against the iteration's wall-clock (the rest is gaps:
launches, host work, while-loop bookkeeping), and the ops with the most total time, grouped
(matmuls, copies, fusions, the rest). Same config as benchmarks/sweep.py (the paper preset on
humanoid_long_thigh with sac.buffer_size 100k, synthetic data; --set for the 16 x 4 layout).

    python benchmarks/sweep_profile.py --learners 1 10 --no-small --set num_envs=16 --set sac.train_freq=4
    python benchmarks/sweep_profile.py --learners 1 2              # CPU (small sizes, as sweep.py)

Writes one JSON line per learner count to --log and benchmarks/results/sweep_profile.json.
"""

import argparse
import collections
import gzip
import json
import re
import tempfile
import time
from pathlib import Path

import jax

import guitar_jax as gj
from guitar_jax.config import parse_sets
from guitar_jax.irl import loop

try:
    from benchmarks.common import machine, write_result
    from benchmarks.env_throughput import reset_buffer
    from benchmarks.guitar_loop import synthetic_expert
    from benchmarks.sweep import ENV, build, make_config
except ImportError:  # run as a script
    from common import machine, write_result
    from env_throughput import reset_buffer
    from guitar_loop import synthetic_expert
    from sweep import ENV, build, make_config

GROUPS = (("matmul", re.compile(r"gemm|cutlass|xmma|cublas|dot|ynn_fusion", re.I)),
          ("copy", re.compile(r"memcpy|memset|copy", re.I)),
          ("fusion", re.compile(r"fusion", re.I)))


def group_of(name: str) -> str:
    return next((g for g, pattern in GROUPS if pattern.search(name)), "other")


def trace_events(trace_file: Path) -> list[dict]:
    """Every event of a perfetto trace (a dict with traceEvents, or the bare list)."""
    trace = json.load(gzip.open(trace_file))
    return trace["traceEvents"] if isinstance(trace, dict) else trace


def device_events(events: list[dict]) -> list[dict]:
    """The trace's complete events on device threads: a GPU's streams ("/device:..." processes),
    or on a CPU the XLA client's op threads, without their "end: " markers and executor spans."""
    processes, threads = {}, {}
    for e in events:
        if e.get("ph") == "M" and e.get("name") == "process_name":
            processes[e["pid"]] = e["args"]["name"]
        if e.get("ph") == "M" and e.get("name") == "thread_name":
            threads[(e["pid"], e.get("tid"))] = e["args"]["name"]
    gpu = any(name.startswith("/device:") for name in processes.values())

    def on_device(e):
        if gpu:
            return processes.get(e["pid"], "").startswith("/device:")
        return (threads.get((e["pid"], e.get("tid")), "").startswith("tf_XLA")
                and not e["name"].startswith(("end: ", "ThunkExecutor")))  # markers and the executor's own spans
    return leaves([e for e in events if e.get("ph") == "X" and "dur" in e and on_device(e)])


def trace_names(events: list[dict]) -> list[str]:
    return sorted({e["args"]["name"] for e in events if e.get("ph") == "M" and "name" in e.get("args", {})})


def leaves(events: list[dict]) -> list[dict]:
    """The events that hold no other event of their thread: the ops themselves, not the while
    loops or executor spans around them (a CPU trace nests them; a GPU's kernels do not nest)."""
    out = []
    by_thread = collections.defaultdict(list)
    for e in events:
        by_thread[(e["pid"], e.get("tid"))].append(e)
    for thread in by_thread.values():
        thread.sort(key=lambda e: (e["ts"], -e["dur"]))
        for e, nxt in zip(thread, thread[1:] + [None]):
            if nxt is None or nxt["ts"] >= e["ts"] + e["dur"]:
                out.append(e)
    return out


def busy_seconds(events: list[dict]) -> float:
    """Seconds in which at least one device op runs (the union of their intervals, all streams)."""
    total, end = 0.0, float("-inf")
    for e in sorted(events, key=lambda e: e["ts"]):
        start, stop = e["ts"], e["ts"] + e["dur"]
        if stop > end:
            total += stop - max(start, end)
            end = stop
    return total * 1e-6


def profile_one(cfg, env, expert, buffer, learners: int, top: int = 12) -> dict:
    print(f"[sweep_profile] {learners} learner(s)", flush=True)
    b = build(cfg, env, expert, buffer, learners, jax.devices()[:1])
    b["states"], _ = b["step"](b["states"])  # warm-up: allocations and the first call's costs
    jax.block_until_ready(b["states"])
    with tempfile.TemporaryDirectory() as folder:
        jax.profiler.start_trace(folder, create_perfetto_trace=True)
        t = time.perf_counter()
        b["states"], _ = b["step"](b["states"])
        jax.block_until_ready(b["states"])
        wall = time.perf_counter() - t
        jax.profiler.stop_trace()
        everything = trace_events(next(Path(folder).rglob("perfetto_trace.json.gz")))
        events = device_events(everything)
        if not events:  # a trace layout this reader does not know: name what it holds instead of a row of zeros
            raise SystemExit(f"error: no device ops found in the trace; its processes and threads: {trace_names(everything)}")
    grad_steps = b["env_steps"] // loop.solver_steps_per_call(cfg, cfg.num_envs) * cfg.sac.grad_steps
    by_name, by_group = collections.defaultdict(lambda: [0, 0.0]), collections.defaultdict(lambda: [0, 0.0])
    for e in events:
        for table, key in ((by_name, e["name"][:80]), (by_group, group_of(e["name"]))):
            table[key][0] += 1
            table[key][1] += e["dur"] * 1e-6
    busy = busy_seconds(events)
    ranked = sorted(by_name.items(), key=lambda kv: -kv[1][1])[:top]
    row = {"learners": learners, "backend": jax.default_backend(), "iteration_wall_s": wall, "device_busy_s": busy,
           "busy_fraction": busy / wall, "ops": len(events), "grad_steps": grad_steps,
           "ops_per_grad_step": len(events) / max(grad_steps, 1),
           "mean_op_us": sum(e["dur"] for e in events) / max(len(events), 1),  # trace times are us
           "groups": {g: {"ops": n, "s": s} for g, (n, s) in sorted(by_group.items(), key=lambda kv: -kv[1][1])},
           "top_ops": [{"name": k, "ops": n, "s": s} for k, (n, s) in ranked]}
    print(f"[sweep_profile] {json.dumps({k: v for k, v in row.items() if k != 'top_ops'})}", flush=True)
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default=ENV)
    p.add_argument("--learners", type=int, nargs="+", default=[1, 2])
    p.add_argument("--small", action=argparse.BooleanOptionalAction, default=None,
                   help="sweep.py's CPU departures (disc_every 640, learner_trajectories 1); default on a CPU only")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--top", type=int, default=12, help="ops listed by total time")
    p.add_argument("--log", type=Path, default=None, help="append each row to this JSON-lines file")
    args = p.parse_args(argv)
    small = jax.default_backend() == "cpu" if args.small is None else args.small
    extra = parse_sets(args.set)
    cfg = make_config(args.env, small, extra)
    env = gj.make_env(args.env)
    expert, buffer = synthetic_expert(env), reset_buffer(env)
    rows = []
    for m in args.learners:
        rows.append(profile_one(cfg, env, expert, buffer, m, args.top))
        if args.log is not None:
            with open(args.log, "a") as f:
                f.write(json.dumps(rows[-1]) + "\n")
    res = {"env": args.env, "small": small, "overrides": extra, "num_envs": cfg.num_envs,
           "train_freq": cfg.sac.train_freq, "disc_every": cfg.disc_every, "rows": rows}
    print(f"wrote {write_result('sweep_profile', res)} on {machine()}")


if __name__ == "__main__":
    main()
