"""Test-session settings: a persistent XLA compilation cache shared by every test run, and XLA:CPU's
backend at -O0 (set before JAX starts its backends, so subprocesses of a test inherit it too)."""

import os
from pathlib import Path

# The suite compiles far more than it runs (tiny programs, a few iterations each): XLA:CPU's LLVM
# backend at -O0 compiles faster, and most of these programs run about as fast. Cold caches, 2-core
# AMD EPYC, 2026-12-25: the full suite 32:01-33:32 -> 26:45, the fast tier 260.7 -> 209.3 s; a few
# run-bound tests lose (docs/reliability.md). GUITAR_JAX_TEST_XLA_OPT=1 keeps XLA's default level.
if os.environ.get("GUITAR_JAX_TEST_XLA_OPT", "") in ("", "0") and "xla_backend_optimization_level" not in os.environ.get("XLA_FLAGS", ""):
    os.environ["XLA_FLAGS"] = (os.environ.get("XLA_FLAGS", "") + " --xla_backend_optimization_level=0").strip()

import jax  # noqa: E402  (after XLA_FLAGS)

# MJX compiles take 15-20 s each on 2 CPU cores; cache them across runs and processes.
_CACHE = os.environ.get("GUITAR_JAX_TEST_CACHE", str(Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)

# The longest files first (cold-cache seconds, 2-core AMD EPYC, 2026-12-25). `--dist loadfile`
# hands each worker whole files in queue order, and xdist orders that queue by each file's number of
# tests (its loadscope reorder): a long file of few tests came last and ran alone at the end, the
# two workers finishing 185 s apart. Longest first, in seconds, evens them; the rest keep their order.
LONGEST_FIRST = ("test_irl.py", "test_compare.py", "test_sweep.py", "test_envs.py", "test_faults.py",
                 "test_resets.py", "test_ppo.py", "test_td3bc.py", "test_gsde.py", "test_rollin.py",
                 "test_walls.py", "test_sac.py", "test_experts.py")


def pytest_configure(config):
    if hasattr(config.option, "loadscopereorder"):  # pytest-xdist's, in the process that schedules
        config.option.loadscopereorder = False


def pytest_collection_modifyitems(config, items):
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # a stable sort: tests keep their order in a file
