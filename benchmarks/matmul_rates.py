"""Float32 matmul rates of XLA (our stack) and torch (SB3's stack) on this machine, side by side.

    python benchmarks/matmul_rates.py [--threads 2] [--rounds 20]

Row 4 compares our GUITAR loop with stable-baselines3 on torch; this says how much of that ratio
the matmul libraries alone set. Two shapes, each timed as the best of `rounds` (the machine is
shared): one 2048^3 product (the roofline of row 2) and a chain of 64 steps of three [256,256]
products (forward, weight-gradient-like transposed and input-gradient-like), the shape of a SAC
update's hidden layers. torch is optional (the `bench` extra); without it its rows say so. XLA runs with
its default dot library (YNNPACK) unless XLA_FLAGS says otherwise: this script does not import
guitar_jax, which turns YNNPACK's dots off (`XLA_FLAGS=--xla_cpu_experimental_ynn_fusion_type=`
gives the Eigen dots guitar_jax runs).
Writes benchmarks/results/matmul_rates-<date>.json.
"""

import argparse
import datetime
import json
import os
import platform
from pathlib import Path

import jax
import jax.numpy as jnp

try:
    from benchmarks.common import best_time, pin_cpus
except ImportError:  # run as a script
    from common import best_time, pin_cpus

CHAIN_STEPS = 64
N = 256


def parse(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--threads", type=int, default=2, help="CPU cores both libraries may use")
    p.add_argument("--rounds", type=int, default=20)
    p.add_argument("--xla-only", action="store_true", help="skip torch (benchmarks/common.py's YNNPACK probe)")
    p.add_argument("--out", default=None)
    return p.parse_args(argv)


CHAIN_FLOPS = 3 * 2 * N**3 * CHAIN_STEPS
BIG_FLOPS = 2 * 2048**3


def xla_rates(rounds: int) -> dict:
    w = jax.random.normal(jax.random.key(0), (N, N)) / N**0.5

    def body(x, _):
        y = jnp.maximum(x @ w, 0.0)
        g = y.T @ x
        return y + 1e-3 * (x @ g), None

    chain = jax.jit(lambda x: jax.lax.scan(body, x, None, length=CHAIN_STEPS)[0])
    x = jnp.ones((N, N))
    a = jnp.ones((2048, 2048))
    big = jax.jit(jnp.dot)
    return {"chain256_gflops": CHAIN_FLOPS / best_time(lambda: chain(x), repeats=rounds) / 1e9,
            "matmul2048_gflops": BIG_FLOPS / best_time(lambda: big(a, a), repeats=max(4, rounds // 3)) / 1e9}


def torch_rates(rounds: int, threads: int) -> dict:
    try:
        import torch
    except ImportError:
        return {"skipped": "torch not installed: pip install -e .[bench]"}
    torch.set_num_threads(threads)
    w = torch.randn(N, N) / N**0.5
    x = torch.ones(N, N)

    def chain():
        y = x
        for _ in range(CHAIN_STEPS):
            z = torch.relu(y @ w)
            g = z.T @ y
            y = z + 1e-3 * (y @ g)
        return y

    a = torch.randn(2048, 2048)
    return {"torch": torch.__version__, "threads": threads,
            "chain256_gflops": CHAIN_FLOPS / best_time(chain, repeats=rounds) / 1e9,
            "matmul2048_gflops": BIG_FLOPS / best_time(lambda: a @ a, repeats=max(4, rounds // 3)) / 1e9}


def main(argv=None):
    args = parse(argv)
    pin_cpus(args.threads)  # before the first computation: XLA sizes its thread pool to the affinity
    date = datetime.date.today().isoformat()
    result = {"benchmark": "matmul_rates", "date": date, "machine": platform.processor() or platform.machine(),
              "jax": jax.__version__, "threads": args.threads, "rounds": args.rounds,
              "command": f"python benchmarks/matmul_rates.py --threads {args.threads} --rounds {args.rounds}",
              "load_avg_1m_start": os.getloadavg()[0], "xla_flags": os.environ.get("XLA_FLAGS", "")}
    result["xla"] = xla_rates(args.rounds)
    result["torch"] = {"skipped": "--xla-only"} if args.xla_only else torch_rates(args.rounds, args.threads)
    t = result["torch"]
    if "chain256_gflops" in t:
        result["torch_over_xla"] = {k: t[k] / result["xla"][k] for k in ("chain256_gflops", "matmul2048_gflops")}
    out = Path(args.out or Path(__file__).parent / "results" / f"matmul_rates-{date}.json")
    out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result))
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
