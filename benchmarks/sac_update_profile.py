"""Where one SAC gradient step's time goes on this backend: XLA's own per-op trace, summed by kind.

    python benchmarks/sac_update_profile.py [--grad-steps 64] [--plain-adam] [--top 12]

Compiles `Learning.update` (Ant sizes: obs 27, act 8, batch 256, 2 x 256; `grad_steps` gradient
steps in one lax.scan), times it, then runs it once under `jax.profiler` and sums the trace's op
events (XLA:CPU's thunks: dots, fusions, copies, ...) by kind and by op, per gradient step. Op
times that add up to about the wall-clock mean the ops ran one after another (a dot uses both
cores inside itself: a [256,256]x[256,256] product above one core's peak rate). Why: the SAC update
runs at ~0.7 of the 2048^3 matmul rate (benchmarks/sac_update.py), and this says whether the rest
is in the dots themselves (small [256, 256] products) or in the elementwise work around them.
"""

import argparse
import collections
import glob
import gzip
import json
import re
import tempfile
import time

import guitar_jax  # noqa: F401  (its XLA:CPU flag, as in every other benchmark)
import jax

try:
    from benchmarks.sac_update_hlo import ant_update
except ImportError:  # run as a script
    from sac_update_hlo import ant_update


def kind_of(op: str) -> str:
    """'dot.12' -> 'dot', 'add_divide_fusion.3' -> 'fusion', 'copy.313' -> 'copy'."""
    base = re.sub(r"\.\d+$", "", op)
    if base.startswith("dot"):
        return "dot"
    if "fusion" in base:
        return "fusion"
    return base


def op_events(trace_dir: str) -> list[dict]:
    path = glob.glob(f"{trace_dir}/plugins/profile/*/*.trace.json.gz")[0]
    events = json.load(gzip.open(path))["traceEvents"]
    # XLA's ops only: not the runtime's own spans (ThunkExecutor::..., Python frames, PjRt
    # bookkeeping, thread-pool regions) nor the "end: <op>" markers of asynchronous ops.
    return [e for e in events if e.get("ph") == "X" and re.fullmatch(r"[\w-]+(\.\d+)?", e["name"])
            and not e["name"].startswith(("ThunkExecutor", "Pjit", "ParseArguments", "DevicePut", "call", "while"))]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grad-steps", type=int, default=64)
    p.add_argument("--plain-adam", action="store_true", help="Adam instead of the paper's optimistic Adam")
    p.add_argument("--top", type=int, default=12, help="ops to list by time")
    args = p.parse_args()
    update, learner, buffer = ant_update(args.grad_steps, not args.plain_adam)
    update = jax.jit(update)
    jax.block_until_ready(update(learner, buffer, None, jax.random.key(1)))
    walls = []
    for i in range(5):
        t = time.perf_counter()
        jax.block_until_ready(update(learner, buffer, None, jax.random.key(2 + i)))
        walls.append(time.perf_counter() - t)
    with tempfile.TemporaryDirectory() as trace_dir:
        jax.profiler.start_trace(trace_dir)
        t = time.perf_counter()
        jax.block_until_ready(update(learner, buffer, None, jax.random.key(9)))
        traced_wall = time.perf_counter() - t
        jax.profiler.stop_trace()
        events = op_events(trace_dir)
    n = args.grad_steps
    by_kind, by_op, count = collections.Counter(), collections.Counter(), collections.Counter()
    for e in events:
        by_kind[kind_of(e["name"])] += e["dur"] / 1e3 / n
        by_op[e["name"]] += e["dur"] / 1e3 / n
        count[kind_of(e["name"])] += 1
    step_ms = min(walls) / n * 1e3
    total = sum(by_kind.values())
    print(f"{jax.devices()[0].device_kind}; {'Adam' if args.plain_adam else 'optimistic Adam'}; one gradient step: "
          f"{step_ms:.2f} ms (best of 5; {traced_wall / n * 1e3:.2f} ms under the profiler), {1e3 / step_ms:.0f} updates/s")
    # Ops that sum to about the wall-clock ran one after another (a dot spreads over the cores inside itself).
    print(f"op time per gradient step: {total:.2f} ms of {traced_wall / n * 1e3:.2f} ms wall-clock under the profiler")
    print("| kind | ops per step | ms per step | share of op time |\n|---|---|---|---|")
    for k, ms in by_kind.most_common():
        print(f"| {k} | {count[k] / n:.0f} | {ms:.3f} | {ms / total:.0%} |")
    for label, keep in (("dots", lambda op: kind_of(op) == "dot"), ("other ops", lambda op: kind_of(op) != "dot")):
        print(f"\ntop {args.top} {label} (ms per gradient step):")
        for op, ms in [(op, ms) for op, ms in by_op.most_common() if keep(op)][:args.top]:
            print(f"  {ms:7.3f}  {op}")


if __name__ == "__main__":
    main()
