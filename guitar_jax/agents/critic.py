"""Critic networks: an ensemble of Q(s, a) MLPs for SAC and a state-value MLP for PPO."""

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp

from guitar_jax.nets import MLP, activation


class QEnsemble(nn.Module):
    """n independent Q(s, a) MLPs, each its own sub-module (`q_0`, `q_1`, ...).

    Separate MLPs rather than one MLP vmapped over stacked weights: XLA's CPU backend sends a
    plain [256,256] x [256,256] product to YNNPACK, but runs the batched [2,256,256] products of
    a vmapped ensemble (above all their weight gradients) through a slower generic dot; measured
    with jax.profiler on 2 (loaded) cores, the batched weight gradient of the hidden layer alone
    took 0.6-1.3 ms of an 8-9 ms update (benchmarks/sac_update.py's update).

    Attributes:
      hidden: hidden widths of each critic.
      n: number of critics (2 for SAC's clipped double Q).

    Call: obs [..., obs], action [..., act] -> q [..., n].
    """

    hidden: Sequence[int] = (256, 256)
    n: int = 2

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        sizes = tuple(self.hidden) + (1,)
        # Two inputs, not their concatenation: see ConcatDense (dQ/da without the obs rows).
        return jnp.concatenate([MLP(layer_sizes=sizes, name=f"q_{i}")(obs, action) for i in range(self.n)], axis=-1)


class ValueNet(nn.Module):
    """V(s): obs [..., obs] -> [...]."""

    hidden: Sequence[int] = (256, 256, 256, 256, 256)
    activation: str = "relu"  # a name of guitar_jax.nets.ACTIVATIONS

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(layer_sizes=tuple(self.hidden) + (1,), activation=activation(self.activation), name="v")(obs)[..., 0]
