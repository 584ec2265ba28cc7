"""Compile and run time of one IRL chunk program (the MM/PPO pointmass config of tests/test_faults.py),
under the XLA_FLAGS of the calling shell: where the test suite's cold time goes.

    for f in "" --xla_backend_optimization_level=0; do XLA_FLAGS="$f" python benchmarks/chunk_compile.py; done

Prints the compile seconds, the seconds of one run of the compiled chunk (mean of 3), and the size
of its StableHLO (lines; `_cholesky` functions, about one per traced MJX step or forward).
"""

import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import jax  # noqa: E402
import test_faults  # noqa: E402  (its small_config is the program under test)

from guitar_jax import run as run_lib  # noqa: E402

cfg = test_faults.small_config()
_, _, init, chunk, _, _ = run_lib._program(cfg)
states = init(jax.random.split(jax.random.key(0), cfg.seeds))
lowered = chunk.lower(states)
text = lowered.as_text()
t = time.time()
compiled = lowered.compile()
compile_s = time.time() - t
jax.block_until_ready(compiled(states))
t = time.time()
for _ in range(3):
    jax.block_until_ready(compiled(states))
run_s = (time.time() - t) / 3
choleskys = len(re.findall(r"func\.func private @_cholesky", text))
print(f"compile {compile_s:.1f} s  run {run_s:.2f} s  stablehlo {text.count(chr(10))} lines, {choleskys} _cholesky")
