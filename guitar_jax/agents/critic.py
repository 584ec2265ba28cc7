"""Critic networks: an ensemble of Q(s, a) MLPs for SAC and a state-value MLP for PPO."""

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from guitar_jax.nets import MLP


class QEnsemble(nn.Module):
    """n independent Q(s, a) MLPs with stacked weights (one batched matmul per layer).

    Attributes:
      hidden: hidden widths of each critic.
      n: number of critics (2 for SAC's clipped double Q).

    Call: obs [..., obs], action [..., act] -> q [..., n].
    """

    hidden: Sequence[int] = (256, 256)
    n: int = 2

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        x = jnp.concatenate([obs, action], axis=-1)
        ensemble = nn.vmap(
            MLP,
            variable_axes={"params": 0},
            split_rngs={"params": True},
            in_axes=None,
            out_axes=-1,
            axis_size=self.n,
        )
        return ensemble(layer_sizes=tuple(self.hidden) + (1,), name="q")(x)[..., 0, :]


class ValueNet(nn.Module):
    """V(s): obs [..., obs] -> [...]."""

    hidden: Sequence[int] = (256, 256, 256, 256, 256)

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(layer_sizes=tuple(self.hidden) + (1,), name="v")(obs)[..., 0]
