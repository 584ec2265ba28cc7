"""guitar_jax: GUITAR and its baselines for inverse RL under misspecification, on MuJoCo MJX."""

__version__ = "0.1.0"

from guitar_jax.envs import list_envs, make_env  # noqa: E402

__all__ = ["__version__", "list_envs", "make_env"]
