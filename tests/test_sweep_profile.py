"""benchmarks/sweep_profile.py reads a profiler trace's device ops: checked on hand-made traces
of the two shapes jax writes (a GPU's kernel streams; a CPU's nested op thread)."""

import gzip
import json

import pytest

from benchmarks.sweep_profile import busy_seconds, device_events, group_of, trace_events


def write_trace(path, processes, threads, events):
    meta = [{"ph": "M", "name": "process_name", "pid": p, "args": {"name": n}} for p, n in processes.items()]
    meta += [{"ph": "M", "name": "thread_name", "pid": p, "tid": t, "args": {"name": n}} for (p, t), n in threads.items()]
    with gzip.open(path, "wt") as f:
        json.dump({"traceEvents": meta + events}, f)
    return path


def op(pid, tid, ts, dur, name):
    return {"ph": "X", "pid": pid, "tid": tid, "ts": ts, "dur": dur, "name": name}


def test_gpu_trace_counts_the_streams_kernels_and_their_union(tmp_path):
    path = write_trace(tmp_path / "t.json.gz", {1: "python", 2: "/device:GPU:0"},
                       {(1, 1): "python", (2, 7): "Stream #7", (2, 8): "Stream #8"},
                       [op(1, 1, 0, 500, "PjitFunction(step)"),  # host side: not a device op
                        op(2, 7, 10, 20, "sm90_xmma_gemm_f32"), op(2, 7, 40, 30, "loop_add_fusion"),
                        op(2, 8, 50, 40, "MemcpyD2D")])
    events = device_events(trace_events(path))
    assert sorted(e["name"] for e in events) == ["MemcpyD2D", "loop_add_fusion", "sm90_xmma_gemm_f32"]
    assert busy_seconds(events) == pytest.approx(70e-6)  # 10-30 and 40-90: the copy overlaps the fusion
    assert [group_of(e["name"]) for e in sorted(events, key=lambda e: e["ts"])] == ["matmul", "fusion", "copy"]


def test_cpu_trace_keeps_the_ops_not_the_spans_around_them(tmp_path):
    client = "tf_XLAPjRtCpuClient/123"
    path = write_trace(tmp_path / "t.json.gz", {1: "/host:CPU"}, {(1, 3): client, (1, 4): "python", (1, 5): client},
                       [op(1, 5, 0, 100, "ThunkExecutor::Execute (wait for completion)"),  # alone on its thread
                        op(1, 3, 0, 100, "ThunkExecutor::Execute"), op(1, 3, 5, 90, "while.1"),
                        op(1, 3, 10, 20, "dot.2"), op(1, 3, 30, 0, "end: dot.2"), op(1, 3, 40, 30, "fusion.3"),
                        op(1, 4, 0, 100, "PjitFunction(step)")])
    events = device_events(trace_events(path))
    assert sorted(e["name"] for e in events) == ["dot.2", "fusion.3"]
    assert busy_seconds(events) == pytest.approx(50e-6)
