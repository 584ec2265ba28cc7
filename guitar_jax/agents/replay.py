"""A device-resident ring replay buffer of `Transition`s.

The buffer is a pytree (flax.struct dataclass), so it lives inside the agent State, vmaps over
seeds and never leaves the device. Insertions overwrite the oldest rows; sampling is uniform
over the rows written so far.

Performance: the buffer is carried through `step`. Inside one `lax.scan` over steps XLA updates
it in place; a host loop calling `jax.jit(step)` should donate the state
(`jax.jit(step, donate_argnums=0)`), otherwise every call copies the whole buffer
(measured: 3 ms instead of 25 us per 512-row insert into a 1e6-row Ant buffer).
"""

from typing import ClassVar

import chex
import flax.struct
import jax
import jax.numpy as jnp

from guitar_jax.types import Transition


@flax.struct.dataclass
class ReplayBuffer:
    """data: Transition with leading axis [capacity]; pos: next row to write; size: rows filled;
    inserted: rows written in all (int32), which lets checkpoints save only the rows new since the
    last save (guitar_jax/checkpoint.py, `ring_checkpoint`)."""

    data: Transition
    pos: jax.Array
    size: jax.Array
    inserted: jax.Array

    # checkpoint.py saves nodes of a class with this flag incrementally (data/pos/size/inserted).
    ring_checkpoint: ClassVar[bool] = True

    @property
    def capacity(self) -> int:
        return self.data.reward.shape[-1]


def init(capacity: int, obs_size: int, action_size: int) -> ReplayBuffer:
    """An empty buffer of `capacity` rows (float32 zeros)."""
    if capacity <= 0:
        raise ValueError(f"replay capacity must be > 0, got {capacity}")
    z = lambda *s: jnp.zeros((capacity,) + s, jnp.float32)
    data = Transition(
        obs=z(obs_size),
        action=z(action_size),
        reward=z(),
        discount=z(),
        next_obs=z(obs_size),
        truncation=z(),
    )
    zero = jnp.zeros((), jnp.int32)
    return ReplayBuffer(data=data, pos=zero, size=zero, inserted=zero)


def insert(buffer: ReplayBuffer, batch: Transition) -> ReplayBuffer:
    """Writes batch (leaves [N, ...], N <= capacity) at rows pos, pos+1, ... (mod capacity).

    One scatter with unique indices (in place when the buffer is donated or scan-carried);
    measured on CPU as fast as a dynamic_update_slice and correct for any N and alignment.
    """
    n = batch.reward.shape[0]
    cap = buffer.capacity
    chex.assert_rank(batch.reward, 1)
    if n > cap:
        raise ValueError(f"cannot insert {n} transitions into a replay buffer of capacity {cap}")
    rows = (buffer.pos + jnp.arange(n, dtype=jnp.int32)) % cap
    data = jax.tree_util.tree_map(
        lambda buf, x: buf.at[rows].set(x.astype(buf.dtype), unique_indices=True, mode="promise_in_bounds"),
        buffer.data,
        batch,
    )
    return ReplayBuffer(data=data, pos=(buffer.pos + n) % cap, size=jnp.minimum(buffer.size + n, cap),
                        inserted=buffer.inserted + n)


def sample(buffer: ReplayBuffer, key: jax.Array, batch_size: int) -> Transition:
    """batch_size rows drawn uniformly with replacement from the filled rows; leaves [batch_size, ...].

    An empty buffer returns row 0 (zeros); callers start sampling only after learning_starts.
    """
    idx = jax.random.randint(key, (batch_size,), 0, jnp.maximum(buffer.size, 1))
    return jax.tree_util.tree_map(lambda x: x.at[idx].get(mode="promise_in_bounds"), buffer.data)
