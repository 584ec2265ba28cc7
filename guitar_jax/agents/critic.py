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
      split_input: feed obs and action as two inputs of the first layer (ConcatDense: dQ/da
        without the obs rows) instead of their concatenation; the params are the same either way.
        `split_input_pays` says when it is faster.

    Call: obs [..., obs], action [..., act] -> q [..., n].
    """

    hidden: Sequence[int] = (256, 256)
    n: int = 2
    split_input: bool = False

    @nn.compact
    def __call__(self, obs: jax.Array, action: jax.Array) -> jax.Array:
        sizes = tuple(self.hidden) + (1,)
        inputs = (obs, action) if self.split_input else (jnp.concatenate([obs, action], axis=-1),)
        return jnp.concatenate([MLP(layer_sizes=sizes, name=f"q_{i}")(*inputs) for i in range(self.n)], axis=-1)


# Split the critic's input above this many obs columns. Measured with the SAC update at batch 256,
# 2 x 256 (same process, alternated, best of 8 rounds; 2-core Xeon, 2026-12-15): Ant (27 obs, 8
# actions) 248 upd/s split vs 273 concatenated; Humanoid (270, 17) 181 split vs 170 concatenated.
# Split pays a second, thin dot per forward and backward; concatenated, the actor's dQ/da also
# computes dQ/dobs, which grows with obs. Between 27 and 270 it is unmeasured.
SPLIT_INPUT_MIN_OBS = 128


def split_input_pays(obs_size: int) -> bool:
    return obs_size > SPLIT_INPUT_MIN_OBS


class ValueNet(nn.Module):
    """V(s): obs [..., obs] -> [...]."""

    hidden: Sequence[int] = (256, 256, 256, 256, 256)
    activation: str = "relu"  # a name of guitar_jax.nets.ACTIVATIONS

    @nn.compact
    def __call__(self, obs: jax.Array) -> jax.Array:
        return MLP(layer_sizes=tuple(self.hidden) + (1,), activation=activation(self.activation), name="v")(obs)[..., 0]
