"""RL maths of guitar_jax.agents.losses and the replay buffer against numbers worked out by hand."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from guitar_jax.agents import losses, replay
from guitar_jax.agents.ppo import tanh_gaussian_entropy
from guitar_jax.types import Transition


def test_gae_three_steps_by_hand():
    # gamma 0.9, lambda 0.5, no episode end:
    # deltas: d0 = 1 + 0.9*2 - 1 = 1.8, d1 = 0 + 0.9*3 - 2 = 0.7, d2 = 2 + 0.9*4 - 3 = 2.6
    # A2 = 2.6; A1 = 0.7 + 0.45*2.6 = 1.87; A0 = 1.8 + 0.45*1.87 = 2.6415
    r = jnp.array([1.0, 0.0, 2.0])
    v = jnp.array([1.0, 2.0, 3.0])
    nv = jnp.array([2.0, 3.0, 4.0])
    ones, zeros = jnp.ones(3), jnp.zeros(3)
    adv, ret = losses.gae(r, v, nv, ones, zeros, 0.9, 0.5)
    np.testing.assert_allclose(adv, [2.6415, 1.87, 2.6], rtol=1e-6)
    np.testing.assert_allclose(ret, [3.6415, 3.87, 5.6], rtol=1e-6)


def test_gae_termination_and_truncation():
    # Step 1 terminates (discount 0, done): d1 = 0 - 2 = -2 and A0 must not see A1.
    r = jnp.array([1.0, 0.0, 2.0])
    v = jnp.array([1.0, 2.0, 3.0])
    nv = jnp.array([2.0, 3.0, 4.0])
    adv, _ = losses.gae(r, v, nv, jnp.array([1.0, 0.0, 1.0]), jnp.array([0.0, 1.0, 0.0]), 0.9, 0.5)
    np.testing.assert_allclose(adv, [1.8 + 0.45 * -2.0, -2.0, 2.6], rtol=1e-6)
    # Step 1 truncated by the time limit: bootstraps from V(s'_1) (d1 = 0.7) but cuts the trace.
    adv, _ = losses.gae(r, v, nv, jnp.ones(3), jnp.array([0.0, 1.0, 0.0]), 0.9, 0.5)
    np.testing.assert_allclose(adv, [1.8 + 0.45 * 0.7, 0.7, 2.6], rtol=1e-6)


def test_lambda_return_advantage_by_hand():
    # The numbers of test_gae_three_steps_by_hand: returns G = [3.6415, 3.87, 5.6];
    # A0 = 1 + 0.9 * 3.87 - 1 = 3.483, A1 = 0 + 0.9 * 5.6 - 2 = 3.04, A2 = 2 + 0.9 * 4 - 3 = 2.6.
    r = jnp.array([1.0, 0.0, 2.0])
    v = jnp.array([1.0, 2.0, 3.0])
    nv = jnp.array([2.0, 3.0, 4.0])
    adv, ret = losses.lambda_return_advantage(r, v, nv, jnp.ones(3), jnp.zeros(3), 0.9, 0.5)
    np.testing.assert_allclose(adv, [3.483, 3.04, 2.6], rtol=1e-6)
    np.testing.assert_allclose(ret, [3.6415, 3.87, 5.6], rtol=1e-6)
    # Step 0 truncated: A0 bootstraps from V(s'_0) = 2, not from G1: 1 + 0.9 * 2 - 1 = 1.8.
    # Step 1 terminates: A1 = 0 - 2 = -2 (and A0 = 1 + 0.9 * G1 - 1, G1 = V(s_1) + (-2) = 0).
    adv, _ = losses.lambda_return_advantage(r, v, nv, jnp.ones(3), jnp.array([1.0, 0.0, 0.0]), 0.9, 0.5)
    np.testing.assert_allclose(adv, [1.8, 3.04, 2.6], rtol=1e-6)
    adv, _ = losses.lambda_return_advantage(r, v, nv, jnp.array([1.0, 0.0, 1.0]), jnp.array([0.0, 1.0, 0.0]),
                                            0.9, 0.5)
    np.testing.assert_allclose(adv, [0.0, -2.0, 2.6], atol=1e-6)


def test_gae_rank_assert():
    with pytest.raises(AssertionError):
        losses.gae(jnp.ones((3, 2)), jnp.ones((3, 2)), jnp.ones((3, 2)), jnp.ones((3, 2)), jnp.ones((3, 2)), 0.9, 0.5)


def test_soft_q_target_by_hand():
    # y = 1 + 0.98 * 1 * (min(5, 4) - 0.2 * (-1.5)) = 1 + 0.98 * 4.3 = 5.214
    y = losses.soft_q_target(jnp.array(1.0), jnp.array(1.0), jnp.array([5.0, 4.0]), jnp.array(-1.5), jnp.array(0.2), 0.98)
    np.testing.assert_allclose(y, 5.214, rtol=1e-6)
    # A termination keeps only the reward.
    y = losses.soft_q_target(jnp.array(1.0), jnp.array(0.0), jnp.array([5.0, 4.0]), jnp.array(-1.5), jnp.array(0.2), 0.98)
    np.testing.assert_allclose(y, 1.0)
    with pytest.raises(AssertionError):
        losses.soft_q_target(jnp.ones(2), jnp.ones(2), jnp.ones((2, 2)), jnp.ones(2), jnp.array(0.2), 0.98)


@pytest.mark.parametrize(
    "log_ratio, adv, expected",
    [
        (np.log(1.5), 2.0, -2.6),  # A > 0, ratio above 1 + eps: clipped at 1.3 -> -1.3 * 2
        (np.log(1.1), 2.0, -2.2),  # inside the range: -1.1 * 2
        (np.log(0.5), 2.0, -1.0),  # A > 0, ratio below 1 - eps: min picks the unclipped 0.5 * 2
        (np.log(0.5), -2.0, 1.4),  # A < 0, ratio below 1 - eps: clipped at 0.7 -> -(0.7 * -2)
        (np.log(1.5), -2.0, 3.0),  # A < 0, ratio above 1 + eps: min picks the unclipped 1.5 * -2
    ],
)
def test_ppo_clip_cases(log_ratio, adv, expected):
    loss = losses.ppo_clip_loss(jnp.array(log_ratio), jnp.array(0.0), jnp.array(adv), 0.3)
    np.testing.assert_allclose(loss, expected, rtol=1e-5)


def test_ppo_clip_gradient_vanishes_when_clipped():
    g = jax.grad(lambda lp: losses.ppo_clip_loss(lp, jnp.array(0.0), jnp.array(2.0), 0.3))
    assert float(g(jnp.log(1.5))) == 0.0
    np.testing.assert_allclose(g(jnp.log(1.1)), -2.2, rtol=1e-5)  # d(-rho A)/dlogp = -rho A


def test_normalize_advantages_and_polyak():
    a = losses.normalize_advantages(jnp.array([1.0, 2.0, 3.0]))
    np.testing.assert_allclose(a, np.array([-1.0, 0.0, 1.0]) / np.std([1.0, 2.0, 3.0]), rtol=1e-5)
    out = losses.polyak({"w": jnp.array(0.0)}, {"w": jnp.array(10.0)}, 0.02)
    np.testing.assert_allclose(out["w"], 0.2, rtol=1e-6)


def test_tanh_gaussian_entropy_matches_monte_carlo():
    # Entropy of tanh(u), u ~ N(0.3, 0.5^2): average of -log p(a) over many samples.
    mean, log_std = jnp.full((1,), 0.3), jnp.full((1,), jnp.log(0.5))
    keys = jax.random.split(jax.random.key(0), 20000)
    est = jax.vmap(lambda k: tanh_gaussian_entropy(mean, log_std, k))(keys).mean()
    u = 0.3 + 0.5 * jax.random.normal(jax.random.key(1), (200000,))
    log_p = -0.5 * ((u - 0.3) / 0.5) ** 2 - jnp.log(0.5) - 0.5 * jnp.log(2 * jnp.pi) - jnp.log(1 - jnp.tanh(u) ** 2)
    np.testing.assert_allclose(est, -log_p.mean(), atol=0.02)


def _batch(start, n):
    x = jnp.arange(start, start + n, dtype=jnp.float32)
    return Transition(obs=x[:, None], action=x[:, None], reward=x, discount=jnp.ones(n), next_obs=x[:, None],
                      truncation=jnp.zeros(n))


def test_replay_ring_wraps_and_samples_filled_rows():
    buf = replay.init(5, 1, 1)
    buf = replay.insert(buf, _batch(0, 3))
    assert int(buf.size) == 3 and int(buf.pos) == 3
    s = replay.sample(buf, jax.random.key(0), 200)
    assert set(np.asarray(s.reward).tolist()) <= {0.0, 1.0, 2.0}
    buf = replay.insert(buf, _batch(3, 3))  # rows 3, 4 then wraps to row 0
    np.testing.assert_array_equal(buf.data.reward, [5.0, 1.0, 2.0, 3.0, 4.0])
    assert int(buf.size) == 5 and int(buf.pos) == 1
    s = replay.sample(buf, jax.random.key(1), 500)
    assert set(np.asarray(s.reward).tolist()) == {1.0, 2.0, 3.0, 4.0, 5.0}
    np.testing.assert_array_equal(s.obs[:, 0], s.reward)  # rows stay aligned across fields
    with pytest.raises(ValueError, match="capacity 5"):
        replay.insert(buf, _batch(0, 6))
