"""Policy solvers and behaviour cloning: pure init/step per algorithm."""

from guitar_jax.agents import bc, ppo, sac

__all__ = ["bc", "ppo", "sac"]
