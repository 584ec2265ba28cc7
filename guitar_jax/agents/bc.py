"""Behaviour cloning into the shared tanh-Gaussian policy format (the BC baselines).

BC(pi_E) trains on expert (s, a); BC(pi_E + pi_B) on the union of expert and offline (s, a): the
caller concatenates the arrays. The loss is the negative log-likelihood of the tanh-Gaussian at
the data actions, with actions clipped into (-1 + eps, 1 - eps) so atanh stays finite (random
tremble actions and saturated expert actions can sit on the bounds). The observation normaliser
is fitted once to the whole dataset and then frozen, so the policy is a plain function of obs.

    cfg = BCConfig(steps=300_000)
    network, params, metrics = bc.train(cfg, obs, actions, jax.random.key(0))
    bc_policy = functools.partial(network.mode, params)     # deterministic BC policy
    # 5 seeds in one vmapped program, sharing the dataset: params' leaves [5, ...].
    network, params, metrics = bc.train_seeds(cfg, obs, actions, jax.random.split(jax.random.key(0), 5))

Pure pieces for use inside another jit / scan / vmap: `init`, `update` (one gradient step on a
given minibatch) and `step` (a `lax.scan` of minibatch steps).
"""

from typing import Any

import chex
import flax.struct
import jax
import jax.numpy as jnp
import numpy as np
import optax
from brax.training.acme import running_statistics

from guitar_jax.policy import PolicyNetwork, PolicyParams
from guitar_jax.config import BCConfig
from guitar_jax.nets import tanh_gaussian_log_prob
from guitar_jax.optim import make_optimizer


@flax.struct.dataclass
class BCState:
    """params: the policy being cloned; opt_state: Adam state of params.network; step: int32."""

    params: PolicyParams
    opt_state: Any
    step: jax.Array


def make_network(cfg: BCConfig, obs_size: int, action_size: int) -> PolicyNetwork:
    return PolicyNetwork(obs_size=obs_size, action_size=action_size, hidden=cfg.hidden)


def _check_data(obs: jax.Array, actions: jax.Array) -> None:
    if obs.ndim != 2 or actions.ndim != 2:
        raise ValueError(f"obs and actions must be [N, obs] and [N, act], got {obs.shape} and {actions.shape}")
    if obs.shape[0] != actions.shape[0]:
        raise ValueError(f"obs and actions must have the same rows, got {obs.shape[0]} and {actions.shape[0]}")
    if obs.shape[0] == 0:
        raise ValueError("the dataset is empty (0 rows)")


def fit_normalizer(cfg: BCConfig, obs: jax.Array) -> running_statistics.RunningStatisticsState:
    """Mean/std of obs [N, obs], in the policy's normaliser format (identity if disabled)."""
    stats = running_statistics.init_state(jax.ShapeDtypeStruct(obs.shape[-1:], jnp.float32))
    if not cfg.normalize_obs:
        return stats
    stats = running_statistics.update(stats, obs.astype(jnp.float32))
    return stats.replace(std=jnp.where(stats.std < cfg.obs_std_floor, 1.0, stats.std))


def _tx(cfg: BCConfig) -> optax.GradientTransformation:
    return make_optimizer(cfg.lr, optimistic=cfg.optimistic)


def init(cfg: BCConfig, obs: jax.Array, actions: jax.Array, key: jax.Array) -> BCState:
    """Fresh policy weights, the normaliser fitted to obs [N, obs], and optimiser state."""
    _check_data(obs, actions)
    network = make_network(cfg, obs.shape[-1], actions.shape[-1])
    params = network.init(key).replace(normalizer=fit_normalizer(cfg, obs))
    return BCState(params=params, opt_state=_tx(cfg).init(params.network), step=jnp.zeros((), jnp.int32))


def loss(cfg: BCConfig, params: PolicyParams, obs: jax.Array, actions: jax.Array) -> tuple[jax.Array, dict]:
    """Mean negative log-likelihood of actions [B, act] under the policy at obs [B, obs].

    Returns:
      (loss [], metrics: bc/loss, bc/mse (mode vs data action), bc/std (mean pre-tanh std)).
    """
    chex.assert_rank([obs, actions], 2)
    chex.assert_equal_shape_prefix([obs, actions], 1)
    network = make_network(cfg, obs.shape[-1], actions.shape[-1])
    mean, log_std = network.distribution(params, obs)
    bound = 1.0 - cfg.action_eps
    pre_tanh = jnp.arctanh(jnp.clip(actions, -bound, bound))
    nll = -jnp.mean(tanh_gaussian_log_prob(pre_tanh, mean, log_std))
    metrics = {
        "bc/loss": nll,
        "bc/mse": jnp.mean(jnp.sum((jnp.tanh(mean) - actions) ** 2, axis=-1)),
        "bc/std": jnp.mean(jnp.exp(log_std)),
    }
    return nll, metrics


def update(cfg: BCConfig, state: BCState, obs: jax.Array, actions: jax.Array) -> tuple[BCState, dict]:
    """One gradient step on the minibatch obs [B, obs], actions [B, act]; the normaliser is fixed."""

    def objective(weights):
        return loss(cfg, state.params.replace(network=weights), obs, actions)

    grads, metrics = jax.grad(objective, has_aux=True)(state.params.network)
    updates, opt_state = _tx(cfg).update(grads, state.opt_state, state.params.network)
    weights = optax.apply_updates(state.params.network, updates)
    return BCState(params=state.params.replace(network=weights), opt_state=opt_state, step=state.step + 1), metrics


def step(
    cfg: BCConfig, state: BCState, obs: jax.Array, actions: jax.Array, key: jax.Array, num_steps: int
) -> tuple[BCState, dict]:
    """`num_steps` (static) minibatch steps on the dataset obs [N, obs], actions [N, act].

    Returns:
      (state, metrics averaged over the steps).
    """
    chex.assert_equal_shape_prefix([obs, actions], 1)

    def body(state, k):
        idx = jax.random.randint(k, (cfg.batch_size,), 0, obs.shape[0])
        return update(cfg, state, obs[idx], actions[idx])

    state, metrics = jax.lax.scan(body, state, jax.random.split(key, num_steps))
    return state, jax.tree.map(jnp.mean, metrics)


# Module-level jits (cfg and num_steps static) so that repeated `train` calls share compiled code;
# the dataset is an argument, not a constant baked into the program.
_init_jit = jax.jit(init, static_argnums=0)
_step_jit = jax.jit(step, static_argnums=(0, 5))


def _init_seeds(cfg: BCConfig, obs: jax.Array, actions: jax.Array, keys: jax.Array) -> BCState:
    # obs and actions are closed over, not mapped: one copy of the dataset serves every seed.
    return jax.vmap(lambda k: init(cfg, obs, actions, k))(keys)


def _step_seeds(cfg: BCConfig, states: BCState, obs: jax.Array, actions: jax.Array, keys: jax.Array,
                num_steps: int) -> tuple[BCState, dict]:
    return jax.vmap(lambda s, k: step(cfg, s, obs, actions, k, num_steps))(states, keys)


_init_seeds_jit = jax.jit(_init_seeds, static_argnums=0)
_step_seeds_jit = jax.jit(_step_seeds, static_argnums=(0, 5))


def _prepare(obs: Any, actions: Any) -> tuple[jax.Array, jax.Array]:
    """obs, actions as float32 arrays; ValueError unless they are [N, obs], [N, act] with actions in [-1, 1]."""
    obs, actions = jnp.asarray(obs, jnp.float32), jnp.asarray(actions, jnp.float32)
    _check_data(obs, actions)
    worst = float(jnp.max(jnp.abs(actions)))
    if not worst <= 1.0 + 1e-6:
        raise ValueError(f"actions must lie in [-1, 1] (the policy's range), got max |a| = {worst}")
    return obs, actions


def _chunks(cfg: BCConfig) -> list[int]:
    """The steps of each compiled call: `log_every` each, the remainder last."""
    chunk = min(cfg.log_every, cfg.steps)
    return [chunk] * (cfg.steps // chunk) + ([cfg.steps % chunk] if cfg.steps % chunk else [])


def train(cfg: BCConfig, obs: Any, actions: Any, key: jax.Array) -> tuple[PolicyNetwork, PolicyParams, dict]:
    """Clones the policy behind (obs [N, obs], actions [N, act]) with `cfg.steps` steps.

    Returns:
      (network, params, metrics): metrics["bc/step"] [K] is the step count after each chunk of
      `log_every` steps and metrics["bc/loss" | "bc/mse" | "bc/std"] [K] the chunk means.
    """
    obs, actions = _prepare(obs, actions)
    init_key, key = jax.random.split(key)
    state = _init_jit(cfg, obs, actions, init_key)
    sizes = _chunks(cfg)
    history: dict[str, list] = {}
    for size, k in zip(sizes, jax.random.split(key, len(sizes))):
        state, m = _step_jit(cfg, state, obs, actions, k, size)
        for name, value in dict(m, **{"bc/step": state.step}).items():
            history.setdefault(name, []).append(value)
    metrics = {name: np.asarray(jax.device_get(values)) for name, values in history.items()}
    return make_network(cfg, obs.shape[-1], actions.shape[-1]), state.params, metrics


def train_seeds(cfg: BCConfig, obs: Any, actions: Any, keys: jax.Array) -> tuple[PolicyNetwork, PolicyParams, dict]:
    """`train` for every key of keys [S] in one vmapped program: seed s gets what
    `train(cfg, obs, actions, keys[s])` gives (the same keys; equal up to float32 rounding).

    Returns:
      (network, params with leaves [S, ...], metrics with leaves [S, K]).
    """
    obs, actions = _prepare(obs, actions)
    split = jax.vmap(jax.random.split)(keys)  # [S, 2]: each seed's (init_key, key), as in `train`
    states = _init_seeds_jit(cfg, obs, actions, split[:, 0])
    sizes = _chunks(cfg)
    chunk_keys = jax.vmap(lambda k: jax.random.split(k, len(sizes)))(split[:, 1])  # [S, K]
    history: dict[str, list] = {}
    for i, size in enumerate(sizes):
        states, m = _step_seeds_jit(cfg, states, obs, actions, chunk_keys[:, i], size)
        for name, value in dict(m, **{"bc/step": states.step}).items():
            history.setdefault(name, []).append(value)
    metrics = {name: np.stack(jax.device_get(values), axis=1) for name, values in history.items()}
    return make_network(cfg, obs.shape[-1], actions.shape[-1]), states.params, metrics
