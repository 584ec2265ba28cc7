"""Reset distributions: `ResetBuffer`s from a dataset's states or from BC roll-ins."""

import jax
import mujoco
import numpy as np

from guitar_jax.envs.build import body_fingerprint, build_model, fingerprint
from guitar_jax.envs.model_check import ModelMismatchError
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.envs.rollout import rollout
from guitar_jax.envs.spec import SpecError, load_spec
from guitar_jax.envs.walls import inside_new_walls
from guitar_jax.envs.wrapper import TrainEnv

__all__ = ["ModelMismatchError", "ResetBuffer", "from_dataset", "from_dataset_among_walls", "from_rollin",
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
