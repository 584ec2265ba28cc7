"""The tanh-Gaussian policy shared by SAC, PPO and BC, TD3+BC's deterministic actor, and their file format.

A policy is a static `PolicyNetwork` (sizes) plus a `PolicyParams` pytree (observation
normaliser and network weights), so that params vmap over seeds and save as one file.
"""

import dataclasses
import json
from pathlib import Path
from typing import Any, Sequence

import flax.serialization
import flax.struct
import jax
import jax.numpy as jnp
from brax.training.acme import running_statistics

from guitar_jax.nets import SDEHead, mlp, tanh_gaussian_log_prob

MIN_STD = 1e-3


@flax.struct.dataclass
class PolicyParams:
    """normalizer: running mean/std of observations; network: MLP weights."""

    normalizer: running_statistics.RunningStatisticsState
    network: Any


@dataclasses.dataclass(frozen=True)
class PolicyNetwork:
    """Sizes of a tanh-Gaussian policy; every method is pure in its params.

    Attributes:
      obs_size: observation width.
      action_size: action width; actions lie in [-1, 1].
      hidden: hidden layer widths.
      activation: hidden activation, a name of guitar_jax.nets.ACTIVATIONS (files written before
        this field existed load as "relu").
    """

    obs_size: int
    action_size: int
    hidden: Sequence[int] = (256, 256)
    activation: str = "relu"

    @property
    def module(self):
        return mlp(self.hidden, 2 * self.action_size, self.activation)

    def init(self, key: jax.Array) -> PolicyParams:
        net = self.module.init(key, jnp.zeros((1, self.obs_size)))
        stats = running_statistics.init_state(jax.ShapeDtypeStruct((self.obs_size,), jnp.float32))
        return PolicyParams(normalizer=stats, network=net)

    def distribution(self, params: PolicyParams, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        """Pre-tanh Gaussian of obs [..., obs] -> (mean, log_std), each [..., act]."""
        x = running_statistics.normalize(obs, params.normalizer)
        out = self.module.apply(params.network, x)
        mean, raw = jnp.split(out, 2, axis=-1)
        std = jax.nn.softplus(raw) + MIN_STD
        return mean, jnp.log(std)

    def sample(self, params: PolicyParams, obs: jax.Array, key: jax.Array) -> tuple[jax.Array, jax.Array]:
        """A stochastic action [..., act] and its log-probability [...]."""
        return self.sample_from_noise(params, obs, jax.random.normal(key, obs.shape[:-1] + (self.action_size,)))

    def sample_from_noise(self, params: PolicyParams, obs: jax.Array, noise: jax.Array) -> tuple[jax.Array, jax.Array]:
        """`sample` with its standard normal draw given: noise [..., act] -> (action, log-probability).
        SAC draws the noise of all gradient steps of a call at once, outside its scan."""
        mean, log_std = self.distribution(params, obs)
        pre_tanh = mean + jnp.exp(log_std) * noise
        return jnp.tanh(pre_tanh), tanh_gaussian_log_prob(pre_tanh, mean, log_std)

    def mode(self, params: PolicyParams, obs: jax.Array) -> jax.Array:
        """The deterministic action tanh(mean), [..., act]."""
        return jnp.tanh(self.distribution(params, obs)[0])

    def act(self, params: PolicyParams, obs: jax.Array, key: jax.Array, deterministic: bool = False) -> jax.Array:
        return self.mode(params, obs) if deterministic else self.sample(params, obs, key)[0]


@dataclasses.dataclass(frozen=True)
class SDEPolicyNetwork(PolicyNetwork):
    """A tanh-Gaussian policy with generalised state-dependent exploration (gSDE; Raffin et al.
    2022), as stable-baselines3's SAC builds it (use_sde=True, full_std, no expln, features not
    learned by the noise, mean clipped to [-clip_mean, clip_mean]).

    Exploration noise is eps(s) = z(s) @ W with z(s) the policy's last hidden features (gradient
    stopped) and W ~ N(0, exp(log_std)^2) a [latent, act] matrix. Held fixed over many steps (the
    SAC collector draws one W per env per `step`), it explores smoothly in time. For one W the
    pre-tanh action is Gaussian with variance z(s)^2 @ exp(2 log_std), so `distribution` returns
    that mean and log-std, and `sample`/log-probabilities (the SAC losses) are the shared
    tanh-Gaussian ones with independent noise per row: same marginal law and the same expected
    gradients as SB3's one W per minibatch, without its correlation across the batch.
    """

    log_std_init: float = -3.0
    clip_mean: float = 2.0
    epsilon: float = 1e-6  # added to the variance (SB3's value)

    @property
    def module(self):
        return SDEHead(tuple(self.hidden), self.action_size, self.log_std_init, activation=self.activation)

    def _forward(self, params: PolicyParams, obs: jax.Array):
        x = running_statistics.normalize(obs, params.normalizer)
        latent, mean, log_std = self.module.apply(params.network, x)
        if self.clip_mean > 0:
            mean = jnp.clip(mean, -self.clip_mean, self.clip_mean)
        return jax.lax.stop_gradient(latent), mean, log_std

    def distribution(self, params: PolicyParams, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        latent, mean, log_std = self._forward(params, obs)
        variance = jnp.square(latent) @ jnp.exp(2.0 * log_std) + self.epsilon
        return mean, 0.5 * jnp.log(variance)

    def exploration_matrices(self, params: PolicyParams, key: jax.Array, batch: int) -> jax.Array:
        """W [batch, latent, act] ~ N(0, exp(log_std)^2): one noise matrix per env."""
        log_std = params.network["params"]["log_std"]
        return jnp.exp(log_std) * jax.random.normal(key, (batch,) + log_std.shape)

    def sample_with(self, params: PolicyParams, obs: jax.Array, matrices: jax.Array) -> jax.Array:
        """Actions [B, act] for obs [B, obs] under fixed per-env noise matrices [B, latent, act]."""
        latent, mean, _ = self._forward(params, obs)
        return jnp.tanh(mean + jnp.einsum("bl,bla->ba", latent, matrices))


@dataclasses.dataclass(frozen=True)
class DeterministicPolicyNetwork(PolicyNetwork):
    """TD3's deterministic actor a = tanh(MLP(normalise(obs))) in the shared PolicyParams format.

    Its behaviour policy (`sample`, used by collectors and the IRL learner episodes) is TD3's
    exploration: Gaussian noise of std `exploration_std` added to the action, then clipped to
    [-1, 1]. It has no tanh-Gaussian `distribution`, so SAC, PPO and the likelihood BC cannot
    train it; `mode` is the policy that is evaluated.
    """

    exploration_std: float = 0.1

    @property
    def module(self):
        return mlp(self.hidden, self.action_size, self.activation)

    def distribution(self, params: PolicyParams, obs: jax.Array) -> tuple[jax.Array, jax.Array]:
        raise TypeError("DeterministicPolicyNetwork (TD3+BC's actor) has no tanh-Gaussian distribution; "
                        "use mode() for its action and sample() for its exploration noise")

    def mode(self, params: PolicyParams, obs: jax.Array) -> jax.Array:
        x = running_statistics.normalize(obs, params.normalizer)
        return jnp.tanh(self.module.apply(params.network, x))

    def sample_from_noise(self, params: PolicyParams, obs: jax.Array, noise: jax.Array) -> tuple[jax.Array, jax.Array]:
        """clip(mode + exploration_std * noise, -1, 1) for standard normal noise [..., act], and the
        log-density [...] of the Gaussian action before the clip (the clip puts mass on the bounds)."""
        std = self.exploration_std
        log_prob = jnp.sum(-0.5 * jnp.square(noise) - jnp.log(std) - 0.5 * jnp.log(2.0 * jnp.pi), axis=-1)
        return jnp.clip(self.mode(params, obs) + std * noise, -1.0, 1.0), log_prob


NETWORKS = {cls.__name__: cls for cls in (PolicyNetwork, SDEPolicyNetwork, DeterministicPolicyNetwork)}


def save_policy(path: str | Path, network: PolicyNetwork, params: PolicyParams, meta: dict | None = None) -> None:
    """Writes sizes, params and a provenance record to one msgpack file (atomically)."""
    path = Path(path)
    payload = {
        "sizes": json.dumps({"kind": type(network).__name__, **dataclasses.asdict(network)}),
        "meta": json.dumps(meta or {}),
        "params": flax.serialization.to_state_dict(jax.device_get(params)),
    }
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_bytes(flax.serialization.msgpack_serialize(payload))
    tmp.replace(path)


def save_learners(folder: str | Path, network: PolicyNetwork, params: PolicyParams, meta: dict) -> None:
    """The learners of a run, params with leaves [seeds, ...], as folder/policies/seed<i>.msgpack
    (each one file `load_policy` reads; meta gets its seed). Rewritten at every evaluation, so a
    run folder always holds its learners' latest policies for `python -m guitar_jax.render`."""
    out = Path(folder) / "policies"
    out.mkdir(parents=True, exist_ok=True)
    params = jax.device_get(params)
    for i in range(jax.tree.leaves(params)[0].shape[0]):
        save_policy(out / f"seed{i}.msgpack", network, jax.tree.map(lambda x: x[i], params), {**meta, "seed_index": i})


def load_policy(path: str | Path) -> tuple[PolicyNetwork, PolicyParams, dict]:
    """Reads a file written by `save_policy`: (network, params, meta)."""
    path = Path(path)
    try:
        payload = flax.serialization.msgpack_restore(path.read_bytes())
        sizes = json.loads(payload["sizes"])
        cls = NETWORKS[sizes.pop("kind", "PolicyNetwork")]  # files before gSDE have no kind
        network = cls(**{**sizes, "hidden": tuple(sizes["hidden"])})
        template = network.init(jax.random.key(0))
        params = flax.serialization.from_state_dict(template, payload["params"])
        meta = json.loads(payload["meta"])
    except FileNotFoundError:
        raise
    except Exception as err:  # msgpack, key or shape errors all mean the same thing to a user
        raise ValueError(f"{path}: not a readable guitar_jax policy file ({type(err).__name__}: {err})") from err
    return network, params, meta
