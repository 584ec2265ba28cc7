"""XLA:CPU's dot library for this process: Eigen rather than YNNPACK.

jaxlib 0.10-0.11 send float32 dots on CPU to YNNPACK. At the sizes of this package (batch 256 x
256-wide MLPs, MJX's small per-body matrices) XLA's own Eigen dots are faster. Measured on the
2-core Xeon, 2026-12-15, alternating runs of each command with and without
`--xla_cpu_experimental_ynn_fusion_type=` (the empty list switches YNNPACK's dot fusions off):
`benchmarks/guitar_loop.py --env ant --envs 16` (the paper's SAC at UTD 1) 132 / 125 / 99 env
steps/s against 104 / 94 / 101; `benchmarks/sac_update.py` 165 / 134 / 149 updates/s against
123 / 121 / 129; `benchmarks/ppo_update.py` 105 / 125 against 101 / 88 minibatch updates/s;
`benchmarks/env_throughput.py --batch 64` Ant 10.7k / 9.0k env steps/s against 6.2k / 7.5k,
Humanoid 4.2k against 3.9k / 3.3k.
Large products lose a little (2048^3), which only the discriminator's batch-4096 step has.

Opt-in: call `guitar_jax.prefer_eigen_dots()` before the first JAX computation of the process
(XLA reads XLA_FLAGS when JAX starts its backends); the main job `python -m guitar_jax.run` does.
It leaves XLA_FLAGS alone when it already names the flag (your choice wins) or when
GUITAR_JAX_KEEP_XLA_FLAGS=1 (to run the main job with XLA's own choice).
"""

from __future__ import annotations

import os
import sys

NAME = "xla_cpu_experimental_ynn_fusion_type"
FLAG = f"--{NAME}="  # the empty list: no YNNPACK fusions
OPT_OUT = "GUITAR_JAX_KEEP_XLA_FLAGS"


def _backends_started() -> bool:
    if "jax" not in sys.modules:
        return False
    try:
        from jax._src import xla_bridge
        return bool(xla_bridge.backends_are_initialized())
    except (ImportError, AttributeError):  # a jax without the helper: assume not yet
        return False


def prefer_eigen_dots() -> bool:
    """Adds FLAG to XLA_FLAGS where that can still take effect; returns whether it did.

    Call it before the first JAX computation: afterwards the backends have read XLA_FLAGS."""
    flags = os.environ.get("XLA_FLAGS", "")
    if os.environ.get(OPT_OUT, "") not in ("", "0") or NAME in flags:
        return False
    if _backends_started():
        return False
    os.environ["XLA_FLAGS"] = f"{flags} {FLAG}".strip()
    return True
