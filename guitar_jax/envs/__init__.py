"""Env registry: variant specs under `envs/` built into `MjxEnv`s on `mujoco.mjx`."""

import functools

from guitar_jax.envs.core import MjxEnv
from guitar_jax.envs.model_check import ModelMismatchError
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.envs.spec import SpecError, load_spec, spec_names
from guitar_jax.envs.wrapper import TrainEnv


def list_envs() -> list[str]:
    """Names of every registered variant."""
    return spec_names()


@functools.lru_cache(maxsize=None)
def make_env(name: str) -> MjxEnv:
    """The env of a registered variant; unknown names raise an error listing the valid ones."""
    return MjxEnv(name)


__all__ = ["MjxEnv", "ModelMismatchError", "ResetBuffer", "SpecError", "TrainEnv", "list_envs", "load_spec", "make_env"]
