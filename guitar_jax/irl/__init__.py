"""Inverse RL: the discriminator f(s, a), the loop that alternates it with a policy solver, and
sweeps of many learners (algorithm x seed) in one program."""

from guitar_jax.irl import discriminator, loop, sweep
from guitar_jax.irl.loop import IRL, IRLState, make
from guitar_jax.irl.sweep import Sweep, SweepState, init_sharded, jit_sharded, make_sweep, shard_sweep

__all__ = ["IRL", "IRLState", "Sweep", "SweepState", "discriminator", "init_sharded", "jit_sharded", "loop", "make",
           "make_sweep", "shard_sweep", "sweep"]
