"""MLPs and policy heads shared by the agents and the discriminator."""

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


class MLP(nn.Module):
    """Plain ReLU MLP; the last layer is linear.

    Attributes:
      layer_sizes: widths of every layer, the output layer included.
      activation: hidden activation.
      kernel_init: initializer of every Dense kernel.
    """

    layer_sizes: Sequence[int]
    activation: Callable[[jax.Array], jax.Array] = nn.relu
    kernel_init: Callable = nn.initializers.lecun_uniform()

    @nn.compact
    def __call__(self, x: jax.Array) -> jax.Array:
        for i, size in enumerate(self.layer_sizes):
            x = nn.Dense(size, kernel_init=self.kernel_init, name=f"dense_{i}")(x)
            if i < len(self.layer_sizes) - 1:
                x = self.activation(x)
        return x


class SDEHead(nn.Module):
    """ReLU trunk -> (latent features, linear mean head) plus gSDE's log-std matrix as a parameter.

    Attributes:
      hidden: trunk widths (the latent is the last one).
      action_size: width of the mean head.
      log_std_init: initial value of every entry of the [latent, action] log-std matrix.
    """

    hidden: Sequence[int]
    action_size: int
    log_std_init: float = -3.0
    kernel_init: Callable = nn.initializers.lecun_uniform()

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        for i, size in enumerate(self.hidden):
            x = nn.relu(nn.Dense(size, kernel_init=self.kernel_init, name=f"dense_{i}")(x))
        mean = nn.Dense(self.action_size, kernel_init=self.kernel_init, name=f"dense_{len(self.hidden)}")(x)
        log_std = self.param("log_std", nn.initializers.constant(self.log_std_init), (x.shape[-1], self.action_size))
        return x, mean, log_std


def mlp(hidden: Sequence[int], out: int) -> MLP:
    """An MLP with hidden widths `hidden` and `out` linear outputs."""
    return MLP(layer_sizes=tuple(hidden) + (out,))


def tanh_gaussian_log_prob(pre_tanh: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Log density of a = tanh(u), u ~ N(mean, exp(log_std)^2), at u = pre_tanh. Shapes [..., A] -> [...]."""
    std = jnp.exp(log_std)
    gauss = -0.5 * (((pre_tanh - mean) / std) ** 2 + 2.0 * log_std + jnp.log(2.0 * jnp.pi))
    # log |d tanh(u)/du| = log(1 - tanh(u)^2), in a form stable for large |u|.
    log_det = 2.0 * (jnp.log(2.0) - pre_tanh - jax.nn.softplus(-2.0 * pre_tanh))
    return jnp.sum(gauss - log_det, axis=-1)
