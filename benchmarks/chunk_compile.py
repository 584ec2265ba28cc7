"""Compile and run time of one IRL chunk program (the MM/PPO pointmass config of tests/test_faults.py),
under the XLA_FLAGS of the calling shell: where the test suite's cold time goes.

    for f in "" --xla_backend_optimization_level=0; do XLA_FLAGS="$f" python benchmarks/chunk_compile.py; done

Prints the seconds to trace and to lower the chunk (paid by every process, even on a persistent
cache hit), the compile seconds, the seconds of one run of the compiled chunk (mean of 3), and the
size of its StableHLO (lines; `_cholesky` functions, about one per traced MJX step or forward).
`--save FILE.npz` also writes the chunk's outputs, to check that a change leaves them bit-identical:

    python benchmarks/chunk_compile.py --save /tmp/a.npz   # before the change, then after it to b.npz
    python -c "import numpy as np; a, b = np.load('/tmp/a.npz'), np.load('/tmp/b.npz'); \
        print(all(np.array_equal(a[k], b[k], equal_nan=True) for k in a.files))"
"""

import re
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import jax  # noqa: E402
import test_faults  # noqa: E402  (its small_config is the program under test)

from guitar_jax import run as run_lib  # noqa: E402

save = sys.argv[sys.argv.index("--save") + 1] if "--save" in sys.argv else None
cfg = test_faults.small_config()
_, _, init, chunk, _, _ = run_lib._program(cfg)
states = init(jax.random.split(jax.random.key(0), cfg.seeds))
t = time.time()
traced = chunk.trace(states)
trace_s = time.time() - t
t = time.time()
lowered = traced.lower()
lower_s = time.time() - t
text = lowered.as_text()
t = time.time()
compiled = lowered.compile()
compile_s = time.time() - t
outputs = jax.block_until_ready(compiled(states))
t = time.time()
for _ in range(3):
    jax.block_until_ready(compiled(states))
run_s = (time.time() - t) / 3
choleskys = len(re.findall(r"func\.func private @_cholesky", text))
if save:
    import numpy as np

    arrays = [np.asarray(x) for x in jax.tree.leaves(jax.device_get(outputs))
              if not jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key)]
    np.savez(save, *arrays)
print(f"trace {trace_s:.1f} s  lower {lower_s:.1f} s  compile {compile_s:.1f} s  run {run_s:.2f} s  stablehlo {text.count(chr(10))} lines, {choleskys} _cholesky")
