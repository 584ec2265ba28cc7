"""Inverse RL: the discriminator f(s, a) and the loop that alternates it with a policy solver."""

from guitar_jax.irl import discriminator, loop
from guitar_jax.irl.loop import IRL, IRLState, make

__all__ = ["IRL", "IRLState", "discriminator", "loop", "make"]
