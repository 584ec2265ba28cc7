"""`ResetBuffer`: device-resident states to reset into, and builders of reset distributions."""

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.tasks import F32


class ModelMismatchError(ValueError):
    """States or data recorded on one model are used with an env of another."""


def check_model(what: str, source_env: str, source_fp: str, nq: int, nv: int, env) -> None:
    """Refuses `what` (recorded on env `source_env`, fingerprint `source_fp`) for `env`."""
    if (nq, nv) != (env.nq, env.nv):
        raise ModelMismatchError(
            f"{what} was recorded on '{source_env}' (nq={nq}, nv={nv}) but the env is '{env.name}' "
            f"(nq={env.nq}, nv={env.nv}): the models differ; use data recorded on '{env.name}'.")
    if source_fp != env.fingerprint:
        raise ModelMismatchError(
            f"{what} was recorded on '{source_env}' (model fingerprint {source_fp}) but the env is "
            f"'{env.name}' (fingerprint {env.fingerprint}): the models differ (bodies, joints or geoms); "
            f"use data recorded on '{env.name}' or an env of the same model.")


@flax.struct.dataclass
class ResetBuffer:
    """States to reset into, all on the device.

    qpos: [N, nq]; qvel: [N, nv]; t: [N] int32 episode step of each state; goal: [N, goal].
    fingerprint / env_name: the model the states were recorded on (checked by `TrainEnv`).
    """

    qpos: jax.Array
    qvel: jax.Array
    t: jax.Array
    goal: jax.Array
    fingerprint: str = flax.struct.field(pytree_node=False, default="")
    env_name: str = flax.struct.field(pytree_node=False, default="")

    @property
    def size(self) -> int:
        return self.qpos.shape[0]

    def sample(self, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
        """One uniformly drawn (qpos [nq], qvel [nv], t [], goal [goal])."""
        i = jax.random.randint(key, (), 0, self.size)
        return self.qpos[i], self.qvel[i], self.t[i], self.goal[i]

    def check(self, env) -> None:
        check_model("reset buffer", self.env_name, self.fingerprint, self.qpos.shape[1], self.qvel.shape[1], env)

    @classmethod
    def create(cls, env, qpos, qvel, t=None, goal=None, *, recorded_on=None) -> "ResetBuffer":
        """A buffer for `env` from host or device arrays; `recorded_on` (name, fingerprint) is checked."""
        qpos = np.asarray(qpos, np.float32)
        qvel = np.asarray(qvel, np.float32)
        n = qpos.shape[0]
        if n == 0:
            raise ValueError("a reset buffer needs at least one state")
        name, fp = recorded_on if recorded_on else (env.name, env.fingerprint)
        check_model("reset buffer", name, fp, qpos.shape[1], qvel.shape[1], env)
        t = np.zeros(n, np.int32) if t is None else np.asarray(t, np.int32)
        if goal is None:
            goal = np.broadcast_to(np.asarray(env.task.default_goal(jax.random.key(0))), (n, env.goal_size))
        if t.shape != (n,) or qvel.shape[0] != n or np.asarray(goal).shape[0] != n:
            raise ValueError(f"reset buffer arrays disagree in length: qpos {qpos.shape}, qvel {qvel.shape}, "
                             f"t {t.shape}, goal {np.asarray(goal).shape}")
        if np.any(t < 0):
            raise ValueError("reset buffer t must be >= 0 (the episode step each state was recorded at)")
        return cls(jnp.asarray(qpos), jnp.asarray(qvel), jnp.asarray(t), jnp.asarray(goal, F32),
                   fingerprint=fp, env_name=name)

    def concat(self, other: "ResetBuffer") -> "ResetBuffer":
        """The union of two buffers of the same model (e.g. expert + offline states)."""
        if (self.fingerprint, self.qpos.shape[1:]) != (other.fingerprint, other.qpos.shape[1:]):
            raise ModelMismatchError(f"cannot mix reset buffers of '{self.env_name}' ({self.fingerprint}) and "
                                     f"'{other.env_name}' ({other.fingerprint})")
        cat = lambda a, b: jnp.concatenate([a, b])
        return self.replace(qpos=cat(self.qpos, other.qpos), qvel=cat(self.qvel, other.qvel),
                            t=cat(self.t, other.t), goal=cat(self.goal, other.goal))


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
    from guitar_jax.envs.wrapper import TrainEnv  # local: the wrapper imports this module

    horizon = env.episode_length
    venv = TrainEnv(env, num_envs, pool_redraw="step")

    @jax.jit
    def roll(key):
        state = venv.reset(key)

        def body(state, _):
            # Record the state the next action is taken from, with its episode step.
            rec = (state.pipeline_state.qpos, state.pipeline_state.qvel, state.info["t"], state.info["goal"])
            return venv.step(state, network.mode(params, state.obs)), rec

        _, rec = jax.lax.scan(body, state, None, length=horizon)
        # Explicit sizes: -1 cannot be inferred for the goal of a goal-free env ([H, N, 0]).
        return jax.tree.map(lambda x: x.reshape((x.shape[0] * x.shape[1],) + x.shape[2:]), rec)

    qpos, qvel, t, goal = jax.device_get(roll(key))
    rows = np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel()[-1].item()).choice(
        qpos.shape[0], size=min(num_states, qpos.shape[0]), replace=False)
    return ResetBuffer.create(env, qpos[rows], qvel[rows], t=t[rows], goal=goal[rows])
