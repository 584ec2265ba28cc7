"""Small RL maths shared by SAC and PPO, written unbatched with rank asserts.

Callers vmap these over batch axes. Every function is pure and tested against numbers worked
out by hand in tests/test_agent_losses.py.
"""

import chex
import jax
import jax.numpy as jnp


def soft_q_target(
    reward: jax.Array,
    discount: jax.Array,
    next_q: jax.Array,
    next_log_prob: jax.Array,
    alpha: jax.Array,
    gamma: float,
) -> jax.Array:
    """SAC's soft Bellman target for one transition.

    y = r + gamma * d * (min_i Q_i'(s', a') - alpha * log pi(a'|s')),  a' ~ pi(.|s').

    Args:
      reward: [] reward of the transition (already relabelled and scaled).
      discount: [] 0.0 at a termination, 1.0 otherwise (a time-limit truncation keeps 1.0:
        next_obs is the true next observation, so bootstrapping is correct there).
      next_q: [n_critics] target critics at (s', a').
      next_log_prob: [] log pi(a'|s').
      alpha: [] entropy temperature.
      gamma: discount factor.

    Returns:
      [] the target, with gradients stopped.
    """
    chex.assert_rank([reward, discount, next_q, next_log_prob, alpha], [0, 0, 1, 0, 0])
    next_v = jnp.min(next_q) - alpha * next_log_prob
    return jax.lax.stop_gradient(reward + gamma * discount * next_v)


def gae(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    discounts: jax.Array,
    dones: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Generalised advantage estimation over one env's unroll of T steps.

    delta_t = r_t + gamma * d_t * V(s'_t) - V(s_t)
    A_t     = delta_t + gamma * lam * (1 - done_t) * A_{t+1},   A_T = 0

    `next_values` are values of the true next observations (before any auto-reset), so a
    time-limit truncation bootstraps from V(s'_t) while a new episode starting at t+1 never
    leaks into A_t (done_t cuts the recursion).

    Args:
      rewards: [T] rewards.
      values: [T] V(s_t).
      next_values: [T] V(s'_t).
      discounts: [T] 0.0 at a termination, else 1.0.
      dones: [T] 1.0 where the episode ended at step t (termination or truncation).
      gamma: discount factor.
      lam: GAE lambda.

    Returns:
      (advantages [T], returns [T] = advantages + values), gradients stopped.
    """
    chex.assert_rank([rewards, values, next_values, discounts, dones], 1)
    chex.assert_equal_shape([rewards, values, next_values, discounts, dones])
    deltas = rewards + gamma * discounts * next_values - values

    def backward(acc, xs):
        delta, done = xs
        acc = delta + gamma * lam * (1.0 - done) * acc
        return acc, acc

    _, adv = jax.lax.scan(backward, jnp.zeros_like(rewards[0]), (deltas, dones), reverse=True)
    adv = jax.lax.stop_gradient(adv)
    return adv, jax.lax.stop_gradient(adv + values)


def lambda_return_advantage(
    rewards: jax.Array,
    values: jax.Array,
    next_values: jax.Array,
    discounts: jax.Array,
    dones: jax.Array,
    gamma: float,
    lam: float,
) -> tuple[jax.Array, jax.Array]:
    """Brax's PPO advantage (brax.training.agents.ppo.losses.compute_gae): a one-step advantage on
    the lambda-returns, A_t = r_t + gamma * d_t * G_{t+1} - V(s_t), where G = `gae`'s returns and
    G_{t+1} is V(s'_t) where the episode ended at t or the unroll does. Equivalently
    A_t = delta_t + sum_{k>=1} gamma^k lam^(k-1) delta_{t+k}: GAE with the weight of every later
    delta divided by lam. At a truncation it bootstraps from V(s'_t) (Brax zeroes the step).

    Same arguments and shapes as `gae`; returns (advantages [T], returns [T]), the returns being `gae`'s.
    """
    _, returns = gae(rewards, values, next_values, discounts, dones, gamma, lam)
    following = jnp.concatenate([returns[1:], next_values[-1:]])
    following = jnp.where(dones > 0, next_values, following)
    adv = rewards + gamma * discounts * following - values
    return jax.lax.stop_gradient(adv), returns


def ppo_clip_loss(log_prob: jax.Array, old_log_prob: jax.Array, advantage: jax.Array, epsilon: float) -> jax.Array:
    """PPO's clipped surrogate for one sample, as a loss (to minimise).

    loss = -min(rho * A, clip(rho, 1 - eps, 1 + eps) * A),  rho = exp(log_prob - old_log_prob).

    Args:
      log_prob: [] log-probability of the stored action under the current policy.
      old_log_prob: [] the same under the behaviour policy.
      advantage: [] (normalised) advantage.
      epsilon: clipping range.
    """
    chex.assert_rank([log_prob, old_log_prob, advantage], 0)
    rho = jnp.exp(log_prob - old_log_prob)
    return -jnp.minimum(rho * advantage, jnp.clip(rho, 1.0 - epsilon, 1.0 + epsilon) * advantage)


def normalize_advantages(adv: jax.Array, eps: float = 1e-8) -> jax.Array:
    """(adv - mean) / (std + eps) over every element of adv [...]."""
    return (adv - jnp.mean(adv)) / (jnp.std(adv) + eps)


def polyak(target, online, tau: float):
    """target <- (1 - tau) * target + tau * online, leaf by leaf."""
    return jax.tree_util.tree_map(lambda t, o: (1.0 - tau) * t + tau * o, target, online)
