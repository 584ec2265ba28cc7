"""Test-session settings: a persistent XLA compilation cache shared by every test run."""

import os
from pathlib import Path

import jax

# MJX compiles take 15-20 s each on 2 CPU cores; cache them across runs and processes.
_CACHE = os.environ.get("GUITAR_JAX_TEST_CACHE", str(Path(__file__).resolve().parents[1] / ".jax_cache"))
jax.config.update("jax_compilation_cache_dir", _CACHE)
jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
