"""Discriminator: hand-computed loss/penalty/gradients, feature views, updates, config errors."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from guitar_jax.irl import discriminator as disc
from guitar_jax.irl.discriminator import Batch, DiscriminatorConfig


def _linear_params(w, b):
    return {"params": {"dense_0": {"kernel": jnp.asarray(w, jnp.float32)[:, None], "bias": jnp.asarray([b], jnp.float32)}}}


# Linear f(x) = 3 x1 + 4 x2 + 0.5 on x = (obs, action): ||grad f|| = 5 everywhere.
LIN_CFG = DiscriminatorConfig(hidden=(), features="full", gp_coef=10.0, gp_target=0.4, lr=1e-3)
LIN_PARAMS = _linear_params([3.0, 4.0], 0.5)
EXPERT = Batch(obs=jnp.array([[1.0], [3.0]]), action=jnp.array([[0.0], [2.0]]))  # f = 3.5, 17.5
LEARNER = Batch(obs=jnp.array([[-1.0], [0.0]]), action=jnp.array([[1.0], [-2.0]]))  # f = 1.5, -7.5


def test_linear_loss_and_penalty_by_hand():
    total, m = disc.loss(LIN_CFG, LIN_PARAMS, EXPERT, LEARNER, jax.random.key(0))
    # E_expert f - E_learner f = 10.5 - (-3) = 13.5; GP = (5 - 0.4)^2 = 21.16 whatever eps is.
    np.testing.assert_allclose(m["disc/expert_f"], 10.5, rtol=1e-6)
    np.testing.assert_allclose(m["disc/learner_f"], -3.0, rtol=1e-6)
    np.testing.assert_allclose(m["disc/gp"], 21.16, rtol=1e-5)
    np.testing.assert_allclose(m["disc/grad_norm"], 5.0, rtol=1e-6)
    np.testing.assert_allclose(total, 13.5 + 211.6, rtol=1e-5)
    np.testing.assert_allclose(m["disc/loss"], total)


def test_linear_gradients_by_hand():
    grads = jax.grad(lambda p: disc.loss(LIN_CFG, p, EXPERT, LEARNER, jax.random.key(1))[0])(LIN_PARAMS)
    g = grads["params"]["dense_0"]
    # dL/dw = mean x_e - mean x_l + 10 * 2 (||w|| - 0.4) w / ||w|| = (2.5, 1.5) + 92 (0.6, 0.8).
    np.testing.assert_allclose(g["kernel"][:, 0], [57.7, 75.1], rtol=1e-5)
    np.testing.assert_allclose(g["bias"], [0.0], atol=1e-6)


def test_relu_penalty_by_hand():
    # f(x) = 3 relu(2 x) on x = obs[:, 0]: grad 6 where x > 0, else 0.
    cfg = DiscriminatorConfig(hidden=(1,), features=(0,), gp_target=0.4)
    params = {
        "params": {
            "dense_0": {"kernel": jnp.array([[2.0]]), "bias": jnp.array([0.0])},
            "dense_1": {"kernel": jnp.array([[3.0]]), "bias": jnp.array([0.0])},
        }
    }
    x_e, x_l = jnp.array([[1.0], [1.0]]), jnp.array([[-1.0], [-1.0]])
    eps = jnp.array([0.75, 0.25])  # interpolates 0.5 (active) and -0.5 (dead)
    gp, norms = disc.gradient_penalty(cfg, params, x_e, x_l, eps)
    np.testing.assert_allclose(norms, [6.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(gp, ((6 - 0.4) ** 2 + 0.4**2) / 2, rtol=1e-6)
    g = jax.grad(lambda p: disc.gradient_penalty(cfg, p, x_e, x_l, eps)[0])(params)["params"]
    assert all(np.all(np.isfinite(x)) for x in jax.tree.leaves(g))
    # Only the active row contributes: d/du (|v u| - 0.4)^2 / 2 = (6 - 0.4) v, d/dv = (6 - 0.4) u.
    np.testing.assert_allclose(g["dense_0"]["kernel"], [[5.6 * 3.0]], rtol=1e-5)
    np.testing.assert_allclose(g["dense_1"]["kernel"], [[5.6 * 2.0]], rtol=1e-5)
    np.testing.assert_allclose(g["dense_0"]["bias"], [0.0], atol=1e-6)


def test_feature_views_select_coordinates():
    obs = jnp.arange(12.0).reshape(3, 4)
    act = -jnp.arange(6.0).reshape(3, 2)
    full = disc.features(DiscriminatorConfig(features="full"), obs, act)
    np.testing.assert_array_equal(full, np.concatenate([obs, act], axis=1))
    np.testing.assert_array_equal(disc.features(DiscriminatorConfig(features="state"), obs, act), obs)
    np.testing.assert_array_equal(disc.features(DiscriminatorConfig(features=(2, 0)), obs, act), obs[:, [2, 0]])
    # Lists (from config files) are accepted and stored as tuples, so the config stays hashable.
    cfg = DiscriminatorConfig(features=[np.int64(3)])
    assert cfg.features == (3,) and type(cfg.features[0]) is int and hash(cfg)
    assert disc.feature_size(cfg, 4, 2) == 1
    assert disc.feature_size(DiscriminatorConfig(features="full"), 4, 2) == 6
    assert disc.feature_size(DiscriminatorConfig(features="state"), 4, 2) == 4
    # The network's input width follows the view.
    state = disc.init(DiscriminatorConfig(hidden=(8,), features=(1, 3)), 4, 2, jax.random.key(0))
    assert state.params["params"]["dense_0"]["kernel"].shape == (2, 8)


def test_reward_is_minus_f_and_ignores_next_obs():
    obs, act = jnp.array([[1.0], [-1.0], [0.0]]), jnp.array([[0.0], [1.0], [-2.0]])
    r = disc.reward(LIN_CFG, LIN_PARAMS, obs, act, jnp.zeros_like(obs))
    np.testing.assert_allclose(r, [-3.5, -1.5, 7.5], rtol=1e-6)
    reward_fn = functools.partial(disc.reward, LIN_CFG)  # the solver's reward_fn signature
    np.testing.assert_allclose(reward_fn(LIN_PARAMS, obs, act, obs + 1.0), r)


def test_oadam_is_optimistic_adam_with_linear_decay():
    cfg = DiscriminatorConfig(hidden=(4,), features="full", lr=1e-2)
    total = 5
    key = jax.random.key(3)
    expert = Batch(obs=jax.random.normal(jax.random.key(4), (8, 2)), action=jnp.ones((8, 1)))
    learner = Batch(obs=jax.random.normal(jax.random.key(5), (8, 2)), action=-jnp.ones((8, 1)))
    state = disc.init(cfg, 2, 1, key)
    ref_tx = optax.optimistic_adam_v2(optax.linear_schedule(1e-2, 0.0, total), alpha=1.0, beta=1.0, nesterov=False)
    ref_params, ref_opt = state.params, ref_tx.init(state.params)
    ours = jax.jit(lambda s, k: disc.update(cfg, s, expert, learner, k, total)[0])

    @jax.jit
    def reference(params, opt, k):
        g = jax.grad(lambda p: disc.loss(cfg, p, expert, learner, k)[0])(params)
        u, opt = ref_tx.update(g, opt, params)
        return optax.apply_updates(params, u), opt

    for t in range(3):
        k = jax.random.key(20 + t)
        state = ours(state, k)
        ref_params, ref_opt = reference(ref_params, ref_opt, k)
    for a, b in zip(jax.tree.leaves(state.params), jax.tree.leaves(ref_params)):
        np.testing.assert_allclose(a, b, rtol=1e-5, atol=1e-7)


def test_updates_separate_expert_from_learner():
    cfg = DiscriminatorConfig(hidden=(32, 32), lr=1e-2, features="full", batch_size=128)
    n, iters = cfg.batch_size, 60

    def data(key, sign):
        k1, k2 = jax.random.split(key)
        return Batch(obs=sign + 0.3 * jax.random.normal(k1, (n, 3)), action=jnp.tanh(sign + 0.3 * jax.random.normal(k2, (n, 1))))

    @jax.jit
    def train(key):
        state = disc.init(cfg, 3, 1, key)

        def body(state, k):
            ke, kl, kg = jax.random.split(k, 3)
            return disc.update(cfg, state, data(ke, 1.0), data(kl, -1.0), kg, iters)

        return jax.lax.scan(body, state, jax.random.split(key, iters))

    state, metrics = train(jax.random.key(0))
    test_e, test_l = data(jax.random.key(100), 1.0), data(jax.random.key(101), -1.0)
    r_e = disc.reward(cfg, state.params, test_e.obs, test_e.action, test_e.obs)
    r_l = disc.reward(cfg, state.params, test_l.obs, test_l.action, test_l.obs)
    assert r_e.shape == (n,)
    assert float(jnp.mean(r_e) - jnp.mean(r_l)) > 0.5, (float(jnp.mean(r_e)), float(jnp.mean(r_l)))
    assert float(metrics["disc/expert_f"][-1]) < float(metrics["disc/learner_f"][-1])
    assert np.all(np.isfinite(metrics["disc/loss"]))
    # The penalty holds grad norms near the 0.4 target rather than letting f grow without bound.
    assert float(metrics["disc/grad_norm"][-1]) < 1.0


def test_vmaps_over_seeds():
    cfg = DiscriminatorConfig(hidden=(8,), features="state", batch_size=16)
    keys = jax.random.split(jax.random.key(0), 3)
    states = jax.vmap(lambda k: disc.init(cfg, 2, 1, k))(keys)
    e = Batch(obs=jnp.ones((16, 2)), action=jnp.zeros((16, 1)))
    l = {"obs": -jnp.ones((16, 2)), "action": jnp.zeros((16, 1))}  # dict batches work too
    step = jax.jit(jax.vmap(lambda s, k: disc.update(cfg, s, e, l, k, 10)))
    states, m = step(states, keys)
    assert m["disc/loss"].shape == (3,) and states.step.shape == (3,)
    # Different seeds, different weights.
    k0 = states.params["params"]["dense_0"]["kernel"]
    assert not np.allclose(k0[0], k0[1])


def test_sample_batch_draws_rows_with_replacement():
    data = Batch(obs=jnp.arange(5.0)[:, None], action=-jnp.arange(5.0)[:, None])
    b = disc.sample_batch(jax.random.key(0), data, 64)
    assert b.obs.shape == (64, 1) and b.action.shape == (64, 1)
    np.testing.assert_array_equal(b.action, -b.obs)  # rows stay paired
    assert set(np.asarray(b.obs[:, 0]).tolist()) <= set(range(5))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"features": "pixels"}, "features"),
        ({"features": ()}, "features"),
        ({"features": (1, 1)}, "features"),
        ({"features": (-1,)}, "features"),
        ({"features": (0.5,)}, "features"),
        ({"hidden": (256, 0)}, "hidden"),
        ({"lr": 0.0}, "lr"),
        ({"gp_coef": -1.0}, "gp_coef"),
        ({"gp_target": -0.1}, "gp_target"),
        ({"batch_size": 0}, "batch_size"),
        ({"lr_final_fraction": 2.0}, "lr_final_fraction"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        DiscriminatorConfig(**kwargs)


def test_bad_sizes_name_the_field():
    cfg = DiscriminatorConfig(hidden=(4,), features=(0, 5))
    with pytest.raises(ValueError, match="features indices \\[5\\]"):
        disc.init(cfg, 5, 1, jax.random.key(0))
    with pytest.raises(ValueError, match="features indices"):
        disc.features(cfg, jnp.zeros((2, 5)), jnp.zeros((2, 1)))
    with pytest.raises(ValueError, match="obs_size"):
        disc.init(DiscriminatorConfig(), 0, 1, jax.random.key(0))
    with pytest.raises(ValueError, match="act_size"):
        disc.init(DiscriminatorConfig(), 3, -2, jax.random.key(0))
    state = disc.init(DiscriminatorConfig(hidden=(4,)), 1, 1, jax.random.key(0))
    with pytest.raises(ValueError, match="total_iterations"):
        disc.update(DiscriminatorConfig(hidden=(4,)), state, EXPERT, LEARNER, jax.random.key(0), 0)
