"""Reset distributions: `ResetBuffer`s from a dataset's states or from BC roll-ins."""

import jax
import numpy as np

from guitar_jax.envs.model_check import ModelMismatchError
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.envs.rollout import rollout
from guitar_jax.envs.wrapper import TrainEnv

__all__ = ["ModelMismatchError", "ResetBuffer", "from_dataset", "from_rollin"]


def from_dataset(dataset, env, *, same_model: bool = True) -> ResetBuffer:
    """The states of a `guitar_jax.data.Dataset` as a reset buffer for `env` (model checked)."""
    dataset.check_env(env, same_model=same_model)
    return ResetBuffer.create(env, dataset.qpos, dataset.qvel, t=dataset.t, goal=dataset.goal,
                              recorded_on=(env.name, env.fingerprint) if not same_model else
                              (dataset.meta.env, dataset.meta.fingerprint))


def from_rollin(env, network, params, num_states: int, key: jax.Array, num_envs: int = 64) -> ResetBuffer:
    """States of BC roll-ins: the paper's resets without a generative model (appendix F).

    The paper rolls the BC policy for t ~ U{0..H-1} steps from the start distribution at each
    reset. Rolling `num_envs` BC episodes of H steps from start states and keeping every visited
    (state, t) gives the same distribution over roll-in states; the buffer only stores states the
    env itself reached by acting, never one set by hand.

    Args:
      network, params: the BC policy (deterministic mode is used).
      num_states: buffer size, drawn uniformly from all visited (state, t).
    """
    horizon = env.episode_length
    venv = TrainEnv(env, num_envs)

    @jax.jit
    def roll(key):
        # Record the state the next action is taken from, with its episode step; refresh after
        # every step: every reset a fresh draw (a no-op but in the pool).
        _, rec = rollout(venv.step, lambda state, _: (network.mode(params, state.obs), None),
                         lambda state, action, aux, nxt: (state.pipeline_state.qpos, state.pipeline_state.qvel,
                                                          state.info["t"], state.info["goal"]),
                         venv.reset(key), None, length=horizon, carry=venv.refresh)
        # Explicit sizes: -1 cannot be inferred for the goal of a goal-free env ([H, N, 0]).
        return jax.tree.map(lambda x: x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:]), rec)

    qpos, qvel, t, goal = jax.device_get(roll(key))
    rows = np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel()[-1].item()).choice(
        qpos.shape[0], size=min(num_states, qpos.shape[0]), replace=False)
    return ResetBuffer.create(env, qpos[rows], qvel[rows], t=t[rows], goal=goal[rows])
