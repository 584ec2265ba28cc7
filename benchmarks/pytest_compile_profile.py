"""A pytest plugin that splits every test's time into JAX tracing, lowering, XLA compilation and the rest.

    COMPILE_PROFILE=/tmp/profile.jsonl python -m pytest -q -n 2 --dist loadfile -p benchmarks.pytest_compile_profile
    python benchmarks/pytest_compile_profile.py /tmp/profile.jsonl      # the table, largest first

Why: the suite's time on 2 cores is mostly compilation; this says which tests compile what, so that
a change aims at the programs that cost. One JSON line per test phase (setup, call, teardown):
nodeid, phase, worker, start (unix s), wall_s, trace_s, lower_s, compile_s, compiles (XLA
compilations run), cache_hits (persistent-cache hits).
"""

import json
import os
import sys
import time

_EVENTS = {
    "/jax/core/compile/jaxpr_trace_duration": "trace_s",
    "/jax/core/compile/jaxpr_to_mlir_module_duration": "lower_s",
    "/jax/core/compile/backend_compile_duration": "compile_s",
}
_acc = {}


def _on_duration(event, secs, **_):
    key = _EVENTS.get(event)
    if key:
        _acc[key] = _acc.get(key, 0.0) + secs
        if key == "compile_s":
            _acc["compiles"] = _acc.get("compiles", 0) + 1


def _on_event(event, **_):
    if event == "/jax/compilation_cache/cache_hits":
        _acc["cache_hits"] = _acc.get("cache_hits", 0) + 1


def pytest_configure(config):
    import jax.monitoring

    jax.monitoring.register_event_duration_secs_listener(_on_duration)
    jax.monitoring.register_event_listener(_on_event)


def _hook(phase):
    import pytest

    @pytest.hookimpl(hookwrapper=True)
    def hook(item, *args):
        path = os.environ.get("COMPILE_PROFILE")
        _acc.clear()
        t0 = time.time()
        yield
        row = {"nodeid": item.nodeid, "phase": phase, "worker": os.environ.get("PYTEST_XDIST_WORKER", "main"),
               "start": t0, "wall_s": time.time() - t0, "trace_s": 0.0, "lower_s": 0.0, "compile_s": 0.0,
               "compiles": 0, "cache_hits": 0, **_acc}
        if path:
            with open(path, "a") as f:
                f.write(json.dumps(row) + "\n")

    return hook


pytest_runtest_setup = _hook("setup")
pytest_runtest_call = _hook("call")
pytest_runtest_teardown = _hook("teardown")


def report(path):
    rows = [json.loads(line) for line in open(path)]
    keys = ("wall_s", "trace_s", "lower_s", "compile_s")
    tot = {k: sum(r[k] for r in rows) for k in keys}
    print("total " + "  ".join(f"{k} {v:7.1f}" for k, v in tot.items()))
    files = {}
    for r in rows:
        f = files.setdefault(r["nodeid"].split("::")[0], dict.fromkeys(keys, 0.0))
        for k in keys:
            f[k] += r[k]
    print("\nper file (wall, trace, lower, compile s)")
    for name, f in sorted(files.items(), key=lambda kv: -kv[1]["wall_s"]):
        print(f"{f['wall_s']:7.1f} {f['trace_s']:6.1f} {f['lower_s']:6.1f} {f['compile_s']:7.1f}  {name}")
    print("\nper worker: first start, last end (s from the first start)")
    t0 = min(r["start"] for r in rows)
    for w in sorted({r["worker"] for r in rows}):
        mine = [r for r in rows if r["worker"] == w]
        print(f"  {w}: {min(r['start'] for r in mine) - t0:7.1f} {max(r['start'] + r['wall_s'] for r in mine) - t0:7.1f}")
    print("\nlargest phases (wall, trace, lower, compile s, compiles, cache hits)")
    for r in sorted(rows, key=lambda r: -r["wall_s"])[:40]:
        print(f"{r['wall_s']:7.1f} {r['trace_s']:6.1f} {r['lower_s']:6.1f} {r['compile_s']:7.1f} {r['compiles']:4d} "
              f"{r['cache_hits']:4d}  {r['phase']:8s} {r['worker']} {r['nodeid']}")


if __name__ == "__main__":
    report(sys.argv[1])
