"""`ResetBuffer`: device-resident states that `TrainEnv` resets into."""

import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.model_check import ModelMismatchError, check_model
from guitar_jax.envs.tasks import F32


@flax.struct.dataclass
class ResetBuffer:
    """States to reset into, all on the device.

    qpos: [N, nq]; qvel: [N, nv]; t: [N] int32 episode step of each state; goal: [N, goal].
    n: [] int32 valid rows (the first n; the rest is padding, never drawn): buffers padded to one
      N (`pad`, `stack`) are data of one shape, so one compiled program runs any of them.
    fingerprint / env_name: the model the states were recorded on (checked by `TrainEnv`).
    dropped: states of the source left out as inside the env's walls (states of the same body
      recorded among other walls, `resets.from_dataset_among_walls`); 0 otherwise.
    """

    qpos: jax.Array
    qvel: jax.Array
    t: jax.Array
    goal: jax.Array
    n: jax.Array | None = None  # None: all N rows valid
    fingerprint: str = flax.struct.field(pytree_node=False, default="")
    env_name: str = flax.struct.field(pytree_node=False, default="")
    dropped: int = flax.struct.field(pytree_node=False, default=0)

    @property
    def size(self) -> int:
        return self.qpos.shape[0]

    @property
    def valid(self) -> jax.Array | int:
        """The number of valid rows: n, or N when unpadded."""
        return self.size if self.n is None else self.n

    def sample(self, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
        """One (qpos [nq], qvel [nv], t [], goal [goal]) drawn uniformly from the valid rows.
        randint draws the same index for n = N as an array as for the int N (checked in test_sweep)."""
        i = jax.random.randint(key, (), 0, self.valid)
        return self.qpos[i], self.qvel[i], self.t[i], self.goal[i]

    def pad(self, size: int) -> "ResetBuffer":
        """The buffer with `size` rows: the valid ones, then copies of row 0 (never drawn)."""
        extra = size - self.size
        if extra < 0:
            raise ValueError(f"cannot pad a reset buffer of {self.size} rows to {size}; pad to >= {self.size}")
        grow = lambda x: jnp.concatenate([x, jnp.broadcast_to(x[:1], (extra,) + x.shape[1:])])
        return self.replace(qpos=grow(self.qpos), qvel=grow(self.qvel), t=grow(self.t), goal=grow(self.goal),
                            n=jnp.asarray(self.valid, jnp.int32))

    @classmethod
    def stack(cls, buffers: list["ResetBuffer"]) -> "ResetBuffer":
        """Buffers of one model padded to the largest and stacked: leaves [M, N, ...], n [M]."""
        models = {(b.fingerprint, b.qpos.shape[1:], b.qvel.shape[1:], b.goal.shape[1:]) for b in buffers}
        if len(models) != 1:
            raise ModelMismatchError(f"cannot stack reset buffers of different models or sizes: "
                                     f"{sorted({(b.env_name, b.fingerprint) for b in buffers})}")
        size = max(b.size for b in buffers)
        # Static fields must agree to stack; a drop count was reported when its buffer was built.
        same_name = [b.pad(size).replace(env_name=buffers[0].env_name, dropped=0) for b in buffers]
        return jax.tree.map(lambda *xs: jnp.stack(xs), *same_name)

    def check(self, env) -> None:
        check_model("reset buffer", self.env_name, self.fingerprint, env, nq=self.qpos.shape[1], nv=self.qvel.shape[1])

    @classmethod
    def create(cls, env, qpos, qvel, t=None, goal=None, *, recorded_on=None) -> "ResetBuffer":
        """A buffer for `env` from host or device arrays; `recorded_on` (name, fingerprint) is checked."""
        qpos = np.asarray(qpos, np.float32)
        qvel = np.asarray(qvel, np.float32)
        n = qpos.shape[0]
        if n == 0:
            raise ValueError("a reset buffer needs at least one state")
        name, fp = recorded_on if recorded_on else (env.name, env.fingerprint)
        check_model("reset buffer", name, fp, env, nq=qpos.shape[1], nv=qvel.shape[1])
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
        if self.n is not None or other.n is not None:
            raise ValueError("concat joins unpadded buffers; concatenate before padding (pad, stack)")
        if (self.fingerprint, self.qpos.shape[1:]) != (other.fingerprint, other.qpos.shape[1:]):
            raise ModelMismatchError(f"cannot mix reset buffers of '{self.env_name}' ({self.fingerprint}) and "
                                     f"'{other.env_name}' ({other.fingerprint})")
        cat = lambda a, b: jnp.concatenate([a, b])
        return self.replace(qpos=cat(self.qpos, other.qpos), qvel=cat(self.qvel, other.qvel),
                            t=cat(self.t, other.t), goal=cat(self.goal, other.goal),
                            dropped=self.dropped + other.dropped)
