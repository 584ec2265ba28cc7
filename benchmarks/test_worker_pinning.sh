#!/usr/bin/env bash
# Cold-cache wall-clock of four test files under `pytest -n 2 --dist loadfile`, with each xdist
# worker pinned to its own core (XLA then sizes its thread pool to 1) and without.
#   bash benchmarks/test_worker_pinning.sh      (README "Test": 599 s pinned vs 525 s, AMD EPYC, 2026-12-17)
# Pinning goes through a throwaway conftest plugin (-p), so tests/conftest.py stays as it is.
set -u
cd "$(dirname "$0")/.."
files="tests/test_sac.py tests/test_ppo.py tests/test_gsde.py tests/test_resets.py"
plugin_dir=$(mktemp -d)
cat > "$plugin_dir/pin_workers.py" <<'PY'
import os
worker = os.environ.get("PYTEST_XDIST_WORKER")  # "gw0", "gw1", ...; imported before jax starts
if worker:
    cpus = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpus[int(worker[2:]) % len(cpus)]})
PY
for pin in 1 0; do
  cache=$(mktemp -d)
  plugin=(); [ "$pin" = 1 ] && plugin=(-p pin_workers)
  start=$(date +%s)
  PYTHONPATH="$plugin_dir${PYTHONPATH:+:$PYTHONPATH}" GUITAR_JAX_TEST_CACHE="$cache" \
    python -m pytest -q -n 2 --dist loadfile "${plugin[@]}" $files -p no:cacheprovider | tail -1
  echo "pinned=$pin wall $(( $(date +%s) - start )) s"
  rm -rf "$cache"
done
