"""Reset distributions: `ResetBuffer`s from a dataset's states or from BC roll-ins (`Rollin`)."""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.model_check import ModelMismatchError
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.envs.tasks import F32
from guitar_jax.envs.wrapper import _where_rows

__all__ = ["ModelMismatchError", "ResetBuffer", "Rollin", "from_dataset", "from_rollin"]


def from_dataset(dataset, env, *, same_model: bool = True) -> ResetBuffer:
    """The states of a `guitar_jax.data.Dataset` as a reset buffer for `env` (model checked)."""
    dataset.check_env(env, same_model=same_model)
    return ResetBuffer.create(env, dataset.qpos, dataset.qvel, t=dataset.t, goal=dataset.goal,
                              recorded_on=(env.name, env.fingerprint) if not same_model else
                              (dataset.meta.env, dataset.meta.fingerprint))


@dataclasses.dataclass(frozen=True)
class Rollin:
    """The paper's resets without a generative model (appendix F), as a pool drawn from a key.

    The paper, at each reset drawn with probability alpha, rolls the BC policy in from a start
    state for t ~ U{0..H-1} steps and hands the learner the state with H - t steps left. A pool
    slot is one such reset: its own t, its own start state, the BC policy's stochastic actions.
    The IRL loop draws a fresh pool with a fresh key every outer iteration, so the solver's
    buffer resets are (up to repeats of a slot within an iteration) the paper's fresh roll-ins.

    A roll-in that terminates (a fall) at or before step t cannot hand over a live state; its
    slot resets to its start state with t = 0, and `draw` reports the fraction that did.

    network, params: the BC policy (`network.sample` is used: stochastic, as the paper's rollout).
    size: pool slots N; one draw costs N * (H - 1) env steps, run as H - 1 steps of N envs.
    terminations: whether a task termination ends a roll-in (the learner's setting).
    """

    env: Any
    network: Any
    params: Any
    size: int
    terminations: bool = True

    def __post_init__(self):
        if self.size <= 0:
            raise ValueError(f"a BC roll-in pool needs size > 0 slots, got {self.size} (Config.rollin_states)")

    def draw(self, key: jax.Array) -> tuple[ResetBuffer, jax.Array]:
        """(a pool of `size` roll-in resets, [] fraction of slots whose roll-in fell); jittable."""
        env, size, horizon = self.env, self.size, self.env.episode_length
        k_t, k_start, k_act = jax.random.split(key, 3)
        t = jax.random.randint(k_t, (size,), 0, horizon)
        start = jax.vmap(env.reset)(jax.random.split(k_start, size))
        snap = lambda s: (s.pipeline_state.qpos, s.pipeline_state.qvel, s.info["goal"])

        def keep_at(k, state, kept):  # each slot keeps the state it reaches after t of its steps
            return jax.tree.map(lambda new, old: _where_rows(t == k, new, old), snap(state), kept)

        def body(carry, x):
            state, kept, fell = carry
            k, k_step = x
            kept = keep_at(k, state, kept)
            state = jax.vmap(env.step)(state, self.network.sample(self.params, state.obs, k_step)[0])
            if self.terminations:  # the state after step k + 1 is terminal: no live hand-over at t >= k + 1
                fell = fell | ((state.done > 0) & (k + 1 <= t))
            return (state, kept, fell), None

        steps = jnp.arange(horizon - 1)
        (state, kept, fell), _ = jax.lax.scan(body, (start, snap(start), jnp.zeros((size,), bool)),
                                              (steps, jax.random.split(k_act, horizon - 1)))
        kept = keep_at(horizon - 1, state, kept)
        qpos, qvel, goal = jax.tree.map(lambda s0, s: _where_rows(fell, s0, s), snap(start), kept)
        buffer = ResetBuffer(qpos.astype(F32), qvel.astype(F32), jnp.where(fell, 0, t).astype(jnp.int32),
                             goal.astype(F32), fingerprint=env.fingerprint, env_name=env.name)
        return buffer, jnp.mean(fell.astype(F32))


def from_rollin(env, network, params, num_states: int, key: jax.Array, terminations: bool = True) -> ResetBuffer:
    """One pool of `num_states` BC roll-in resets (see `Rollin`), drawn once from `key`."""
    return jax.jit(Rollin(env, network, params, num_states, terminations).draw)(key)[0]
