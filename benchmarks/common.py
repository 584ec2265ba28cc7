"""Helpers shared by the benchmarks: timing, machine description, result files."""

import datetime
import json
import os
import platform
import time
from pathlib import Path

import jax

RESULTS = Path(__file__).resolve().parent / "results"


def pin_cpus(threads: int) -> None:
    """Keeps this process on its first `threads` CPUs (no-op where it has no more, or off Linux).

    Call it from a script's main() before its first JAX computation: XLA sizes its CPU thread pool
    to the affinity when its backend starts, not when jax is imported.
    """
    if hasattr(os, "sched_setaffinity") and threads < len(os.sched_getaffinity(0)):
        os.sched_setaffinity(0, sorted(os.sched_getaffinity(0))[:threads])


def machine() -> str:
    """A short machine label, e.g. 'cpu2-AMD-EPYC' or 'gpu-NVIDIA-H100-80GB-HBM3'."""
    dev = jax.devices()[0]
    if dev.platform == "gpu":
        return "gpu-" + dev.device_kind.replace(" ", "-")
    cpu = platform.processor() or "cpu"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"cpu{os.cpu_count()}-" + "-".join(cpu.split()[:3])


def best_time(fn, *args, repeats: int = 3) -> float:
    """Fastest wall-clock seconds of `fn(*args)` over `repeats` runs, after one warm-up (compile)."""
    jax.block_until_ready(fn(*args))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - t0)
    return min(times)


def best_times(fns: dict, rounds: int = 5) -> dict:
    """Fastest seconds of each zero-argument callable, timed in alternation over `rounds`.

    Alternating the candidates inside one run means a burst of load on this shared machine hits
    all of them alike, so their ratio stays meaningful.
    """
    for fn in fns.values():
        jax.block_until_ready(fn())
    best = {name: float("inf") for name in fns}
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn())
            best[name] = min(best[name], time.perf_counter() - t0)
    return best


def emit_row(row: dict, out: str | None = None) -> dict:
    """A standalone script's result: row plus device, cpus, machine and date, printed as JSON and,
    given out, written there."""
    row = {**row, "device": jax.devices()[0].device_kind, "cpus": os.cpu_count(),
           "machine": platform.processor() or platform.machine(), "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}
    print(json.dumps(row, indent=1))
    if out:
        with open(out, "w") as f:
            json.dump(row, f, indent=1)
    return row


def write_result(name: str, payload: dict) -> Path:
    """Writes benchmarks/results/<name>-<machine>-<date>.json and returns its path."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    stamp = datetime.date.today().isoformat()
    payload = {"benchmark": name, "machine": machine(), "date": stamp, "jax": jax.__version__,
               "devices": [d.device_kind for d in jax.devices()], **payload}
    path = RESULTS / f"{name}-{machine()}-{stamp}.json"
    path.write_text(json.dumps(payload, indent=2))
    return path



def ynnpack_matmul_gflops(repeats: int = 9, threads: int = 2) -> float | None:
    """XLA's 2048^3 float32 matmul rate with its default dot library (YNNPACK), from a fresh process
    of benchmarks/matmul_rates.py (which does not import guitar_jax), best of `repeats`.

    guitar_jax turns YNNPACK's dots off in its own processes (guitar_jax/_xla_flags.py: faster
    at our sizes), which makes XLA's 2048^3 rate Eigen's; the roofline of a fraction should be the
    best rate the machine reaches, so the benchmarks take the larger of the two. None on failure.
    """
    import subprocess
    import sys
    import tempfile

    from guitar_jax import _xla_flags

    flags = " ".join(f for f in os.environ.get("XLA_FLAGS", "").split() if _xla_flags.NAME not in f)
    env = {**os.environ, "XLA_FLAGS": flags, _xla_flags.OPT_OUT: "1"}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "rates.json"
        # matmul_rates.py times 2048^3 max(4, rounds // 3) times.
        cmd = [sys.executable, str(Path(__file__).with_name("matmul_rates.py")), "--xla-only", "--threads", str(threads),
               "--rounds", str(3 * repeats), "--out", str(out)]
        try:
            subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600, check=True)
            return float(json.loads(out.read_text())["xla"]["matmul2048_gflops"])
        except (subprocess.SubprocessError, OSError, ValueError, KeyError):
            return None
