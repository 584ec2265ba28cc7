"""The IRL discriminator f(s, a): an integral-probability-metric critic with a gradient penalty.

The dual IRL loop (paper Algorithm 1/2, appendix G) alternates a no-regret step on f with an RL
step on the reward r = -f. f minimises

    L(f) = E_expert[f(x)] - E_learner[f(x)] + gp_coef * mean((||grad_x f(x_hat)|| - gp_target)^2),

where x = features(s, a) and x_hat = eps * x_expert + (1 - eps) * x_learner, eps ~ U[0, 1] per
sample. Minimising L pushes f down on expert pairs and up on learner pairs, so r = -f is high on
expert-like pairs: f is a cost. (The team brief and REFERENCE.md write the first two terms as
E_learner[f] - E_expert[f]; minimised, that would make -f high on *learner* pairs, against their
own "reward = -f is high on expert-like (s, a)". The public code minimises
f_expert.mean() - f_learner.mean() + 10 * gp with reward -f, which is what we do. Read their
form as the f-player's objective to maximise, with the penalty subtracted.) The penalty (Gulrajani et al. 2017, with the public code's target 0.4) keeps f
roughly 0.4-Lipschitz along the expert-learner segments, i.e. a bounded reward class.

Everything here is a pure function of a frozen `DiscriminatorConfig` (hashable: pass it as a static
argument) and pytrees, so it jits, scans and vmaps over seeds.

No-regret step: one optimistic-Adam step per outer iteration with persistent moments,
u_t = -lr_t (2 r_t - r_{t-1}), r_t the Adam direction, lr_t = lr (1 - t / total_iterations)
(linear decay over outer iterations): the optimistic online-gradient method that the paper names
(Daskalakis et al. 2018), run as a no-regret learner over the outer iterations, the optimism term
being the previous iteration's direction. (optax's first optimistic step is -lr r_1, not
-2 lr r_1, since it takes r_0 = r_1.) The public PyTorch code builds a fresh OAdam every outer
iteration instead, which makes each update a signed-gradient step of size 2 lr_t.
"""

from typing import Any, Mapping

import chex
import flax.struct
import jax
import jax.numpy as jnp
import optax

from guitar_jax.config import DiscriminatorConfig
from guitar_jax.nets import mlp
from guitar_jax.optim import make_optimizer



@flax.struct.dataclass
class Batch:
    """(s, a) pairs: obs [N, obs], action [N, act]. Any object with these fields (a `Transition`)
    or a dict with these keys is accepted wherever a batch is."""

    obs: jax.Array
    action: jax.Array


@flax.struct.dataclass
class DiscState:
    """params: weights of f; opt_state: optimiser moments; step: updates taken so far (int32)."""

    params: Any
    opt_state: Any
    step: jax.Array


def _obs_action(batch: Any) -> tuple[jax.Array, jax.Array]:
    if isinstance(batch, Mapping):
        return batch["obs"], batch["action"]
    return batch.obs, batch.action


def feature_size(cfg: DiscriminatorConfig, obs_size: int, act_size: int) -> int:
    """Width of the features f sees; raises ValueError for indices outside [0, obs_size)."""
    if isinstance(cfg.features, tuple):
        bad = [i for i in cfg.features if i >= obs_size]
        if bad:
            raise ValueError(
                f"features indices {bad} are out of range for obs_size {obs_size} (valid: 0..{obs_size - 1})"
            )
        return len(cfg.features)
    return obs_size + act_size if cfg.features == "full" else obs_size


def features(cfg: DiscriminatorConfig, obs: jax.Array, action: jax.Array) -> jax.Array:
    """The view of (s, a) that f sees: obs [..., obs], action [..., act] -> [..., feature_size]."""
    feature_size(cfg, obs.shape[-1], action.shape[-1])  # range check, at trace time
    if cfg.features == "full":
        return jnp.concatenate([obs, action], axis=-1)
    if cfg.features == "state":
        return obs
    return obs[..., jnp.asarray(cfg.features)]


def _module(cfg: DiscriminatorConfig):
    return mlp(cfg.hidden, 1)


def apply(cfg: DiscriminatorConfig, params: Any, x: jax.Array) -> jax.Array:
    """f on features x [N, F] -> [N]."""
    chex.assert_rank(x, 2)
    return _module(cfg).apply(params, x)[:, 0]


def _tx(cfg: DiscriminatorConfig) -> optax.GradientTransformation:
    # Unit step size: the decayed lr_t is applied in `update`, so the state does not depend on
    # the number of outer iterations and scale_by_learning_rate's sign flip is kept.
    return make_optimizer(1.0, optimistic=True)


def init(cfg: DiscriminatorConfig, obs_size: int, act_size: int, key: jax.Array) -> DiscState:
    """Fresh weights and optimiser state for f."""
    for name, value in (("obs_size", obs_size), ("act_size", act_size)):
        if not (isinstance(value, int) and value > 0):
            raise ValueError(f"{name} must be a positive int, got {value!r}")
    size = feature_size(cfg, obs_size, act_size)
    params = _module(cfg).init(key, jnp.zeros((1, size)))
    return DiscState(params=params, opt_state=_tx(cfg).init(params), step=jnp.zeros((), jnp.int32))


def gradient_penalty(
    cfg: DiscriminatorConfig, params: Any, x_expert: jax.Array, x_learner: jax.Array, eps: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """mean((||grad_x f(x_hat)|| - gp_target)^2) at x_hat = eps x_expert + (1 - eps) x_learner.

    Args:
      x_expert, x_learner: features [N, F]. eps: mixing weights [N].
    Returns:
      (penalty [], grad norms [N]).
    """
    chex.assert_equal_shape([x_expert, x_learner])
    chex.assert_shape(eps, (x_expert.shape[0],))
    x_hat = eps[:, None] * x_expert + (1.0 - eps[:, None]) * x_learner
    # Rows do not interact in an MLP, so the gradient of the sum is each row's own gradient.
    grads = jax.grad(lambda x: jnp.sum(apply(cfg, params, x)))(x_hat)
    # safe_norm: exact norm, zero (not NaN) derivative where a ReLU net's gradient vanishes.
    norms = jax.vmap(lambda g: optax.safe_norm(g, 0.0))(grads)
    return jnp.mean((norms - cfg.gp_target) ** 2), norms


def loss(
    cfg: DiscriminatorConfig, params: Any, expert_batch: Any, learner_batch: Any, key: jax.Array
) -> tuple[jax.Array, dict[str, jax.Array]]:
    """L = E_expert[f] - E_learner[f] + gp_coef * GP, on batches of N pairs each (f is a cost).

    Args:
      expert_batch, learner_batch: obs [N, obs], action [N, act] (same N: the penalty pairs rows).
      key: draws eps ~ U[0, 1] per interpolate.
    Returns:
      (loss [], metrics: disc/loss, disc/gp, disc/expert_f, disc/learner_f, disc/grad_norm).
    """
    obs_e, act_e = _obs_action(expert_batch)
    obs_l, act_l = _obs_action(learner_batch)
    chex.assert_rank([obs_e, act_e, obs_l, act_l], 2)
    chex.assert_equal_shape([obs_e, obs_l])
    chex.assert_equal_shape([act_e, act_l])
    x_e = features(cfg, obs_e, act_e)
    x_l = features(cfg, obs_l, act_l)
    f_e = apply(cfg, params, x_e)
    f_l = apply(cfg, params, x_l)
    eps = jax.random.uniform(key, (x_e.shape[0],), dtype=x_e.dtype)
    gp, norms = gradient_penalty(cfg, params, x_e, x_l, eps)
    total = jnp.mean(f_e) - jnp.mean(f_l) + cfg.gp_coef * gp
    metrics = {
        "disc/loss": total,
        "disc/gp": gp,
        "disc/expert_f": jnp.mean(f_e),
        "disc/learner_f": jnp.mean(f_l),
        "disc/grad_norm": jnp.mean(norms),
    }
    return total, metrics


def learning_rate(cfg: DiscriminatorConfig, step: jax.Array, total_iterations: int | jax.Array) -> jax.Array:
    """lr_t = lr * (1 - (1 - final_fraction) * min(t / total_iterations, 1)): the linear decay."""
    frac = jnp.clip(step / total_iterations, 0.0, 1.0)
    return cfg.lr * (1.0 - (1.0 - cfg.lr_final_fraction) * frac)


def update(
    cfg: DiscriminatorConfig,
    state: DiscState,
    expert_batch: Any,
    learner_batch: Any,
    key: jax.Array,
    total_iterations: int | jax.Array,
) -> tuple[DiscState, dict[str, jax.Array]]:
    """One no-regret step on f (call once per outer iteration).

    Args:
      state: current f and optimiser state; state.step counts the updates done so far.
      expert_batch, learner_batch: obs [N, obs], action [N, act].
      key: PRNG key for the penalty's interpolates.
      total_iterations: number of outer iterations the lr decays over (int, or a scalar array).
    Returns:
      (new state, metrics of the loss at the old params plus disc/lr).
    """
    if isinstance(total_iterations, int) and total_iterations <= 0:
        raise ValueError(f"total_iterations must be > 0, got {total_iterations}")
    grads, metrics = jax.grad(lambda p: loss(cfg, p, expert_batch, learner_batch, key), has_aux=True)(
        state.params
    )
    lr_t = learning_rate(cfg, state.step, total_iterations)
    direction, opt_state = _tx(cfg).update(grads, state.opt_state, state.params)
    updates = jax.tree.map(lambda u: lr_t * u, direction)
    params = optax.apply_updates(state.params, updates)
    metrics = dict(metrics, **{"disc/lr": lr_t})
    return DiscState(params=params, opt_state=opt_state, step=state.step + 1), metrics


def cost(cfg: DiscriminatorConfig, params: Any, batch: Any) -> jax.Array:
    """f(s, a) of a batch (obs [N, obs], action [N, act]) -> [N]."""
    obs, action = _obs_action(batch)
    return apply(cfg, params, features(cfg, obs, action))


def reward(cfg: DiscriminatorConfig, params: Any, obs: jax.Array, action: jax.Array, next_obs: jax.Array) -> jax.Array:
    """r = -f(s, a): obs [N, obs], action [N, act] -> [N]; next_obs is unused.

    Has the solver's `reward_fn(reward_params, obs, action, next_obs)` signature once cfg is bound:
    `functools.partial(discriminator.reward, cfg)`.
    """
    del next_obs
    return -apply(cfg, params, features(cfg, obs, action))


def shifted_reward(cfg: DiscriminatorConfig, params_and_shift: tuple, obs: jax.Array, action: jax.Array,
                   next_obs: jax.Array) -> jax.Array:
    """r = shift - f(s, a), reward_params = (params, shift []); the loop's Config.reward_shift."""
    params, shift = params_and_shift
    return shift + reward(cfg, params, obs, action, next_obs)


def sample_batch(key: jax.Array, batch: Any, n: int) -> Batch:
    """n rows drawn uniformly with replacement (e.g. 50 expert pairs -> a batch of 4096)."""
    obs, action = _obs_action(batch)
    idx = jax.random.randint(key, (n,), 0, obs.shape[0])
    return Batch(obs=obs[idx], action=action[idx])
