"""Reset distributions: `ResetBuffer`s from a dataset's states or from BC roll-ins (`Rollin`)."""

import dataclasses
from typing import Any

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from guitar_jax.config.schema import ROLLIN_ACTIONS
from guitar_jax.envs.build import body_fingerprint, build_model, fingerprint
from guitar_jax.envs.model_check import ModelMismatchError
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.envs.spec import SpecError, load_spec
from guitar_jax.envs.tasks import F32
from guitar_jax.envs.walls import inside_new_walls
from guitar_jax.envs.wrapper import _where_rows

__all__ = ["ModelMismatchError", "ResetBuffer", "Rollin", "from_dataset", "from_dataset_among_walls", "from_rollin",
           "recorded_model", "same_body"]


def from_dataset(dataset, env, *, same_model: bool = True) -> ResetBuffer:
    """The states of a `guitar_jax.data.Dataset` as a reset buffer for `env` (model checked)."""
    dataset.check_env(env, same_model=same_model)
    return ResetBuffer.create(env, dataset.qpos, dataset.qvel, t=dataset.t, goal=dataset.goal,
                              recorded_on=(env.name, env.fingerprint) if not same_model else
                              (dataset.meta.env, dataset.meta.fingerprint))


def recorded_model(dataset) -> mujoco.MjModel:
    """The model `dataset` was recorded on, rebuilt from its env's spec.

    Raises:
      ModelMismatchError: the env of that name builds another model today (the data is stale).
    """
    model = build_model(load_spec(dataset.meta.env))
    if fingerprint(model) != dataset.meta.fingerprint:
        raise ModelMismatchError(
            f"dataset recorded on env '{dataset.meta.env}' (model {dataset.meta.fingerprint}), which builds model "
            f"{fingerprint(model)} today: the data is of an older model. Collect it again "
            f"(python -m guitar_jax.data collect ...).")
    return model


def same_body(dataset, env) -> bool:
    """Whether `dataset` was recorded on env's robot, among the same walls or others.

    False where its env no longer builds the model it was recorded on: the body cannot be confirmed.
    """
    if dataset.meta.fingerprint == env.fingerprint:
        return True
    try:
        recorded = recorded_model(dataset)
    except (ModelMismatchError, SpecError):
        return False
    return body_fingerprint(recorded) == env.body_fingerprint


def from_dataset_among_walls(dataset, env) -> ResetBuffer:
    """The states of `dataset`, recorded on env's body among other maze walls, as a reset buffer for `env`.

    States that would sit inside one of env's walls (walls.inside_new_walls: a wall-colliding geom
    deeper in env's walls than it was in the recorder's) are dropped; the buffer's `dropped`
    counts them. The buffer names env's model: its states are checked valid there.

    Raises:
      ModelMismatchError: the body differs (or the sizes), or every state is inside env's walls.
    """
    dataset.check_env(env, same_model=False)
    recorded = recorded_model(dataset)
    if body_fingerprint(recorded) != env.body_fingerprint:
        raise ModelMismatchError(
            f"dataset recorded on env '{dataset.meta.env}' (body {body_fingerprint(recorded)}) has another body "
            f"than env '{env.name}' (body {env.body_fingerprint}): only states of the same body move to other walls. "
            f"Use states recorded on {env.name!r}'s body.")
    inside = inside_new_walls(recorded, env.mj_model, dataset.qpos)
    keep = ~inside
    if not keep.any():
        raise ModelMismatchError(f"every one of the {len(keep)} states recorded on '{dataset.meta.env}' sits inside "
                                 f"a wall of '{env.name}': no state to reset into. Use states recorded on {env.name!r}'s maze, or "
                                 f"BC roll-ins (--set reset_mode=bc_rollin).")
    goal = None if dataset.goal is None else dataset.goal[keep]
    buffer = ResetBuffer.create(env, dataset.qpos[keep], dataset.qvel[keep], t=dataset.t[keep], goal=goal)
    return buffer.replace(dropped=int(inside.sum()))


@dataclasses.dataclass(frozen=True)
class Rollin:
    """The paper's resets without a generative model (appendix F), as a pool drawn from a key.

    The paper, at each reset drawn with probability alpha, rolls the BC policy in from a start
    state for t ~ U{0..H-1} steps and hands the learner the state with H - t steps left. A pool
    slot is one such reset: its own t, its own start state, the BC policy's actions.
    The IRL loop draws a fresh pool with a fresh key every outer iteration, so the solver's
    buffer resets are (up to repeats of a slot within an iteration) the paper's fresh roll-ins.

    A roll-in that terminates (a fall) at or before step t cannot hand over a live state; its
    slot resets to its start state with t = 0, and `draw` reports the fraction that did.

    network, params: the BC policy.
    size: pool slots N; one draw costs N * (H - 1) env steps, run as H - 1 steps of N envs.
    terminations: whether a task termination ends a roll-in (the learner's setting).
    actions: "sample" (`network.sample`, the BC policy's own stochastic actions) or "mode" (its
      deterministic tanh(mean)); the paper's "roll out the BC policy" does not say which. A fit to
      trembled data has a wide std, and its samples fall where its mode does not
      (benchmarks/rollin_fell.py). In a sweep it is a member's data instead, a bool array (True:
      mode), so members that differ in it share one program (irl.sweep).
    """

    env: Any
    network: Any
    params: Any
    size: int
    terminations: bool = True
    actions: str = "sample"

    def __post_init__(self):
        if self.size <= 0:
            raise ValueError(f"a BC roll-in pool needs size > 0 slots, got {self.size} (Config.rollin_states)")
        if isinstance(self.actions, str) and self.actions not in ROLLIN_ACTIONS:
            raise ValueError(f"roll-in actions '{self.actions}' are unknown; valid: {', '.join(ROLLIN_ACTIONS)} "
                             f"(Config.rollin_actions)")

    @property
    def by_mode(self):
        """Whether the roll-in acts by the policy's mode: a bool, or a sweep member's bool array."""
        return self.actions == "mode" if isinstance(self.actions, str) else self.actions

    def act(self, obs: jax.Array, key: jax.Array) -> jax.Array:
        """The roll-in's actions [N, act] at obs [N, obs]."""
        if not isinstance(self.actions, str):  # a sweep member's flag: both, then its choice
            return jnp.where(self.actions, self.network.mode(self.params, obs),
                             self.network.sample(self.params, obs, key)[0])
        if self.actions == "mode":
            return self.network.mode(self.params, obs)
        return self.network.sample(self.params, obs, key)[0]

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
            state = jax.vmap(env.step)(state, self.act(state.obs, k_step))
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


def from_rollin(env, network, params, num_states: int, key: jax.Array, terminations: bool = True,
                actions: str = "sample") -> ResetBuffer:
    """One pool of `num_states` BC roll-in resets (see `Rollin`), drawn once from `key`."""
    return jax.jit(Rollin(env, network, params, num_states, terminations, actions).draw)(key)[0]
