"""`MjxEnv`: one variant on `mujoco.mjx`, with Brax's `Env` interface and `State`."""

import functools

import jax
import jax.numpy as jnp
import mujoco
from brax.envs.base import Env, State
from mujoco import mjx

from guitar_jax.envs.build import body_fingerprint, build_model, fingerprint, world_fingerprint
from guitar_jax.envs.spec import load_spec
from guitar_jax.envs.tasks import F32, make_task

# Native MuJoCo's bound on a sane state (mjMAXVAL, checked by mj_checkPos / mj_checkVel).
MAX_STATE_VALUE = 1e10


class MjxEnv(Env):
    """An unbatched env of one registered variant.

    `reset` and `step` return States whose leaves have identical shapes, dtypes and weak types,
    so a jitted step compiles once. `info` holds `t` (int32 step index of the episode), `goal`
    ([goal], empty for locomotion) and task bookkeeping (e.g. `hallway` in the block maze).
    Actions lie in [-1, 1] and are mapped linearly onto each actuator's control range.
    """

    def __init__(self, name: str):
        self.spec = load_spec(name)
        self.name = name
        self.mj_model: mujoco.MjModel = build_model(self.spec)
        self.mjx_model = mjx.put_model(self.mj_model)
        self.task = make_task(self.spec, self.mj_model)
        self.fingerprint = fingerprint(self.mj_model)
        # The robot and the maze's walls apart: states move between worlds of one body (resets.py).
        self.body_fingerprint = body_fingerprint(self.mj_model)
        self.world_fingerprint = world_fingerprint(self.mj_model)
        self.n_substeps = self.spec.substeps
        self.episode_length = self.spec.episode_length
        self.nq, self.nv, self.nu = self.mj_model.nq, self.mj_model.nv, self.mj_model.nu
        self.goal_size = self.task.goal_size
        lo, hi = self.mj_model.actuator_ctrlrange.T
        self._ctrl_lo, self._ctrl_hi = jnp.asarray(lo, F32), jnp.asarray(hi, F32)
        # Jitted once per env, so every call site (rollout step, auto-reset, learner episodes,
        # evaluation) reuses one trace of the MJX pipeline instead of tracing it again.
        self._forward = jax.jit(functools.partial(mjx.forward, self.mjx_model))
        self._physics = jax.jit(self._substeps)
        self._obs_size = int(jax.eval_shape(self.reset, jax.random.key(0)).obs.shape[-1])

    # --- brax.envs.base.Env interface -------------------------------------------------------
    @property
    def observation_size(self) -> int:
        return self._obs_size

    @property
    def action_size(self) -> int:
        return self.nu

    @property
    def backend(self) -> str:
        return "mjx"

    @property
    def dt(self) -> float:
        """Seconds of simulated time per env step."""
        return float(self.mj_model.opt.timestep) * self.n_substeps

    @property
    def sys(self):
        return self.mjx_model

    def reset(self, rng: jax.Array) -> State:
        """A state from the start distribution (t = 0)."""
        k1, k2 = jax.random.split(rng)
        qpos, qvel, goal = self.task.start(k1)
        return self.reset_to(qpos, qvel, jnp.zeros((), jnp.int32), k2, goal)

    def sample_start(self, rng: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """qpos [nq], qvel [nv], goal [goal] of the start distribution, without physics."""
        return self.task.start(rng)

    def reset_to(self, qpos: jax.Array, qvel: jax.Array, t: jax.Array, rng: jax.Array,
                 goal: jax.Array | None = None) -> State:
        """A state at (qpos [nq], qvel [nv]) and episode step t; goal defaults to the task's."""
        if goal is None:
            goal = self.task.default_goal(rng)
        data = mjx.make_data(self.mjx_model).replace(
            qpos=jnp.asarray(qpos, F32), qvel=jnp.asarray(qvel, F32))
        data = self._forward(data)
        goal = jnp.asarray(goal, F32)
        info = {"t": jnp.asarray(t, jnp.int32), "goal": goal, **self.task.init_info(data, goal)}
        return State(
            pipeline_state=data,
            obs=self.task.observation(data, goal),
            reward=jnp.zeros((), F32),
            done=jnp.zeros((), F32),
            metrics={**self.task.zero_metrics(), "physics_reset": jnp.zeros((), F32)},
            info=info,
        )

    def step(self, state: State, action: jax.Array) -> State:
        """One env step: n_substeps of `mjx.step` with the action held.

        A step whose physics blows up (a NaN, or a coordinate past native MuJoCo's 1e10) is undone
        and ends the episode with reward 0, as Playground's envs end one on a NaN. Native MuJoCo
        resets such a simulation itself; MJX does not, and one NaN state would reach the replay
        buffer, the observation normaliser and the discriminator of that learner (a NaN learner
        state stopped a 15-learner maze run on an H100 at 87% of its env steps, 2026-12-25).
        """
        action = jnp.clip(action, -1.0, 1.0)
        ctrl = self._ctrl_lo + (action + 1.0) * 0.5 * (self._ctrl_hi - self._ctrl_lo)
        data0 = state.pipeline_state
        data = self.physics(data0.replace(ctrl=ctrl))
        stable = physics_ok(data)
        data = jax.tree.map(lambda new, old: jnp.where(stable, new, old), data, data0)
        reward, terminated, metrics, updates = self.task.reward(data0, data, ctrl, action, state.info, self.dt)
        info = {**state.info, **updates, "t": state.info["t"] + 1}
        return state.replace(
            pipeline_state=data,
            obs=self.task.observation(data, info["goal"]),
            reward=jnp.where(stable, reward, 0.0).astype(F32),
            done=jnp.where(stable, terminated.astype(F32), 1.0).astype(F32),
            # 1.0 where this step was undone: the solvers report the fraction (train/physics_reset_fraction)
            metrics={**state.metrics, **metrics, "physics_reset": jnp.where(stable, 0.0, 1.0).astype(F32)},
            info=info,
        )

    def physics(self, data: mjx.Data) -> mjx.Data:
        """n_substeps of `mjx.step`."""
        return self._physics(data)

    def _substeps(self, data: mjx.Data) -> mjx.Data:
        """n_substeps of `mjx.step` in a loop, so the step body compiles once."""
        step = functools.partial(mjx.step, self.mjx_model)
        return jax.lax.fori_loop(0, self.n_substeps, lambda _, d: step(d), data)

    def __repr__(self) -> str:
        return f"MjxEnv({self.name!r}, obs={self.observation_size}, act={self.action_size}, H={self.episode_length})"


def physics_ok(data: mjx.Data) -> jax.Array:
    """[] bool: qpos and qvel finite and within MAX_STATE_VALUE."""
    x = jnp.concatenate([data.qpos, data.qvel])
    return jnp.all(jnp.isfinite(x) & (jnp.abs(x) <= MAX_STATE_VALUE))
