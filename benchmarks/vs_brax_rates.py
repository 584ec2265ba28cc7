"""Steady env steps/s per seed, ours against Brax's, re-read from a vs_brax.py log.

The per-seed JSONs of runs before 2026-12-22 kept only the old figure (median of all chunks but
the first; Brax's second chunk, which compiles again, got into it). The log prints every chunk's
rate, so this applies `vs_brax.steady_rate` to both sides again, and adds the time-weighted rate
over the same chunks (equal env steps per chunk: their harmonic mean).

    python benchmarks/vs_brax_rates.py benchmarks/results/vs_brax_ppo-gpu-h200-2026-12-22-20M-945eaca.log
"""

import argparse
import re
import sys

import numpy as np

try:
    from benchmarks import vs_brax
except ImportError:  # run as a script
    import vs_brax

RUN = re.compile(r"^(ppo|sac) (ours|brax) seed (\d+)$")
CHUNK = re.compile(r"^\s+(ours|brax) step\s+(\d+) return\s+\S+ sps\s+(\d+)$")


def chunk_rates(lines) -> dict:
    """{(algo, impl, seed): [env steps/s of each timed chunk]} from a vs_brax log's lines."""
    runs, current = {}, None
    for line in lines:
        line = line.rstrip("\n")
        if m := RUN.match(line):
            current = (m.group(1), m.group(2), int(m.group(3)))
            runs[current] = []
        elif (m := CHUNK.match(line)) and current is not None and int(m.group(2)) > 0:
            runs[current].append(float(m.group(3)))  # Brax's step-0 line is its first evaluation, untimed
    return runs


def steady_figures(rates: list[float]) -> tuple[float, float]:
    """(steady_rate, time-weighted rate over the same chunks)."""
    steady = np.asarray(vs_brax.steady_chunks(rates))
    return vs_brax.steady_rate(rates), float(len(steady) / np.sum(1.0 / steady))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("log", help="a log of benchmarks/vs_brax.py (or bench.sh vs_brax_ppo)")
    args = p.parse_args(argv)
    try:
        with open(args.log) as f:
            runs = chunk_rates(f)
    except OSError as err:
        p.error(f"cannot read {args.log}: {err}")
    pairs = sorted({(a, s) for a, _, s in runs if (a, "ours", s) in runs and (a, "brax", s) in runs})
    if not pairs:
        p.error(f"{args.log}: no seed with both an 'ours' and a 'brax' run (lines like 'ppo ours seed 0')")
    print(f"steady = median of chunks {vs_brax.WARMUP_CHUNKS + 1}+; weighted = env steps / time over them")
    print("| algo | seed | ours steady | Brax steady | ratio | ours weighted | Brax weighted | ratio |")
    print("|---|---|---|---|---|---|---|---|")
    totals = {}
    for algo, seed in pairs:
        (o_med, o_w), (b_med, b_w) = (steady_figures(runs[(algo, impl, seed)]) for impl in ("ours", "brax"))
        totals.setdefault(algo, []).append((o_w, b_w))
        print(f"| {algo} | {seed} | {o_med:,.0f} | {b_med:,.0f} | {o_med / b_med:.4f} | {o_w:,.0f} | {b_w:,.0f} | "
              f"{o_w / b_w:.4f} |")
    for algo, rows in totals.items():
        o, b = np.mean([r[0] for r in rows]), np.mean([r[1] for r in rows])
        print(f"{algo}: mean weighted rate over {len(rows)} seeds, ours {o:,.0f}, Brax {b:,.0f}: {o / b:.4f}x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
