"""MLPs and policy heads shared by the agents and the discriminator."""

from typing import Callable, Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp


# Hidden activations by name (configs and policy files name them): ReLU is SAC's and the paper's,
# swish Brax's PPO networks'.
ACTIVATIONS = {"relu": nn.relu, "swish": nn.swish, "tanh": nn.tanh}


def activation(name: str) -> Callable[[jax.Array], jax.Array]:
    if name not in ACTIVATIONS:
        raise ValueError(f"activation {name!r} is not one of {', '.join(ACTIVATIONS)}")
    return ACTIVATIONS[name]


class MLP(nn.Module):
    """Plain MLP (ReLU unless told); the last layer is linear.

    Attributes:
      layer_sizes: widths of every layer, the output layer included.
      activation: hidden activation.
      kernel_init: initializer of every Dense kernel.
    """

    layer_sizes: Sequence[int]
    activation: Callable[[jax.Array], jax.Array] = nn.relu
    kernel_init: Callable = nn.initializers.lecun_uniform()

    @nn.compact
    def __call__(self, *inputs: jax.Array) -> jax.Array:
        """inputs [..., d_1], ..., [..., d_k]: the MLP of their concatenation [..., sum d]."""
        for i, size in enumerate(self.layer_sizes):
            if i == 0 and len(inputs) > 1:
                x = ConcatDense(size, kernel_init=self.kernel_init, name="dense_0")(*inputs)
            else:
                x = nn.Dense(size, kernel_init=self.kernel_init, name=f"dense_{i}")(inputs[0] if i == 0 else x)
            if i < len(self.layer_sizes) - 1:
                x = self.activation(x)
        return x


class ConcatDense(nn.Module):
    """nn.Dense of concatenate(inputs, -1), with the same parameters (kernel [sum d, features],
    bias) and initialisation, computed as sum_i x_i @ kernel[rows of x_i] + bias.

    Why: the gradient with respect to one input then only touches that input's kernel rows. SAC's
    actor loss differentiates Q(s, a) with respect to a alone; through a concatenated Dense, XLA
    computes the gradient for every obs column too and slices it (humanoid: 287 columns for 17).
    """

    features: int
    kernel_init: Callable = nn.initializers.lecun_uniform()

    @nn.compact
    def __call__(self, *inputs: jax.Array) -> jax.Array:
        sizes = [x.shape[-1] for x in inputs]
        kernel = self.param("kernel", self.kernel_init, (sum(sizes), self.features))
        bias = self.param("bias", nn.initializers.zeros_init(), (self.features,))
        y, start = bias, 0
        for x, size in zip(inputs, sizes):
            y = y + x @ kernel[start:start + size]
            start += size
        return y


class SDEHead(nn.Module):
    """MLP trunk (ReLU unless told) -> (latent features, linear mean head) plus gSDE's log-std
    matrix as a parameter.

    Attributes:
      hidden: trunk widths (the latent is the last one).
      action_size: width of the mean head.
      log_std_init: initial value of every entry of the [latent, action] log-std matrix.
    """

    hidden: Sequence[int]
    action_size: int
    log_std_init: float = -3.0
    kernel_init: Callable = nn.initializers.lecun_uniform()
    activation: str = "relu"

    @nn.compact
    def __call__(self, x: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        act = activation(self.activation)
        for i, size in enumerate(self.hidden):
            x = act(nn.Dense(size, kernel_init=self.kernel_init, name=f"dense_{i}")(x))
        mean = nn.Dense(self.action_size, kernel_init=self.kernel_init, name=f"dense_{len(self.hidden)}")(x)
        log_std = self.param("log_std", nn.initializers.constant(self.log_std_init), (x.shape[-1], self.action_size))
        return x, mean, log_std


def mlp(hidden: Sequence[int], out: int, act: str = "relu") -> MLP:
    """An MLP with hidden widths `hidden`, activation `act` (a name of ACTIVATIONS) and `out` linear outputs."""
    return MLP(layer_sizes=tuple(hidden) + (out,), activation=activation(act))


def tanh_gaussian_log_prob(pre_tanh: jax.Array, mean: jax.Array, log_std: jax.Array) -> jax.Array:
    """Log density of a = tanh(u), u ~ N(mean, exp(log_std)^2), at u = pre_tanh. Shapes [..., A] -> [...]."""
    std = jnp.exp(log_std)
    gauss = -0.5 * (((pre_tanh - mean) / std) ** 2 + 2.0 * log_std + jnp.log(2.0 * jnp.pi))
    # log |d tanh(u)/du| = log(1 - tanh(u)^2), in a form stable for large |u|.
    log_det = 2.0 * (jnp.log(2.0) - pre_tanh - jax.nn.softplus(-2.0 * pre_tanh))
    return jnp.sum(gauss - log_det, axis=-1)
