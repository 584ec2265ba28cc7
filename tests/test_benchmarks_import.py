"""Importing a benchmark module only defines things: no argv parsing, no exit, no CPU pinning,
no environment changes (the suite and the tests import them; only their main() may do those)."""

import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MODULES = sorted(f"benchmarks.{p.stem}" for p in (ROOT / "benchmarks").glob("*.py") if p.stem != "__init__")

# Runs in a fresh interpreter under an argv no benchmark accepts: a module that parses argv at
# import exits, one that pins CPUs or sets env vars leaves a difference behind.
PROBE = r"""
import json, os, sys
sys.argv = ["bogus.py", "--no-such-flag", "--threads", "1", "--envs", "1"]
import guitar_jax  # its own import-time XLA_FLAGS choice is tested in test_xla_flags.py
env, cpus = dict(os.environ), sorted(os.sched_getaffinity(0))
problems = {}
for name in json.loads(sys.argv_modules):
    try:
        __import__(name)
    except BaseException as err:  # SystemExit from argparse included
        problems[name] = f"import raised {type(err).__name__}: {err}"
        continue
    now_env, now_cpus = dict(os.environ), sorted(os.sched_getaffinity(0))
    changed = sorted(k for k in set(env) | set(now_env) if env.get(k) != now_env.get(k))
    if changed:
        problems[name] = f"changed os.environ: {changed}"
    if now_cpus != cpus:
        problems[name] = f"changed the CPU affinity: {cpus} -> {now_cpus}"
    env, cpus = now_env, now_cpus
print("RESULT " + json.dumps(problems))
"""


def test_benchmark_modules_import_without_side_effects():
    assert len(MODULES) > 10, MODULES  # the glob found the package
    code = PROBE.replace("sys.argv_modules", repr(json.dumps(MODULES)))
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    proc = subprocess.run([sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    lines = [line for line in proc.stdout.splitlines() if line.startswith("RESULT ")]
    assert proc.returncode == 0 and lines, f"probe failed (rc {proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}"
    problems = json.loads(lines[-1][len("RESULT "):])
    assert problems == {}, "benchmark modules with import-time side effects (move them into main()):\n" + "\n".join(
        f"  {k}: {v}" for k, v in problems.items())
