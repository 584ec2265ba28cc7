"""Behaviour cloning: recovers a known linear-tanh policy, fits a union of behaviours, errors."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from guitar_jax.agents import bc
from guitar_jax.agents.bc import BCConfig
from guitar_jax.policy import load_policy, save_policy
from guitar_jax.nets import tanh_gaussian_log_prob

OBS_MEAN = np.array([1.0, -2.0, 0.5], np.float32)
OBS_STD = np.array([1.0, 2.0, 0.5], np.float32)
W = np.array([[0.8, -0.5, 1.2], [-1.0, 0.3, 0.6]], np.float32)  # [act, obs], on standardised obs
B = np.array([0.2, -0.1], np.float32)
CFG = BCConfig(steps=1500, batch_size=256, lr=3e-3, hidden=(64, 64), log_every=500)


def _states(key, n, lo=-np.inf, hi=np.inf):
    z = np.asarray(jax.random.normal(key, (4 * n, 3)))
    z = z[(z[:, 0] > lo) & (z[:, 0] < hi)][:n]
    assert len(z) == n
    return OBS_MEAN + OBS_STD * z


def _linear_tanh(obs, w, noise_key=None, noise=0.05):
    pre = ((obs - OBS_MEAN) / OBS_STD) @ w.T + B
    if noise_key is not None:
        pre = pre + noise * np.asarray(jax.random.normal(noise_key, pre.shape))
    return np.tanh(pre).astype(np.float32)


@pytest.fixture(scope="module")
def linear_fit():
    obs = _states(jax.random.key(0), 2048)
    actions = _linear_tanh(obs, W, jax.random.key(1))
    return obs, actions, bc.train(CFG, obs, actions, jax.random.key(2))


def test_recovers_linear_tanh_policy(linear_fit):
    obs, _, (network, params, metrics) = linear_fit
    held_out = _states(jax.random.key(3), 512)
    err = np.abs(np.asarray(network.mode(params, held_out)) - _linear_tanh(held_out, W))
    assert err.mean() < 0.03 and np.quantile(err, 0.95) < 0.08, (err.mean(), np.quantile(err, 0.95))
    # Maximum likelihood also recovers the 0.05 pre-tanh noise of the data (init: softplus(0) ~ 0.69).
    assert abs(float(metrics["bc/std"][-1]) - 0.05) < 0.02, metrics["bc/std"]
    assert metrics["bc/loss"][-1] < metrics["bc/loss"][0]
    np.testing.assert_array_equal(metrics["bc/step"], [500, 1000, 1500])
    # The normaliser is the dataset's mean and std.
    np.testing.assert_allclose(params.normalizer.mean, obs.mean(0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(params.normalizer.std, obs.std(0), rtol=1e-3)


def test_policy_round_trips_through_the_shared_format(linear_fit, tmp_path):
    obs, _, (network, params, _) = linear_fit
    save_policy(tmp_path / "bc.msgpack", network, params, {"algo": "bc"})
    network2, params2, meta = load_policy(tmp_path / "bc.msgpack")
    assert network2 == network and meta == {"algo": "bc"}
    np.testing.assert_allclose(network2.mode(params2, obs[:16]), network.mode(params, obs[:16]), atol=1e-6)


def test_mix_fits_the_union_of_two_behaviours():
    # Behaviour E acts on states with z0 < 0, behaviour B (a different linear policy) on z0 > 0.
    w_b = -W[::-1]
    # 1024 + 1024 rows: the same shapes as the other fits, so the compiled steps are shared.
    obs_e = _states(jax.random.key(10), 1024, hi=0.0)
    obs_b = _states(jax.random.key(11), 1024, lo=0.0)
    act_e, act_b = _linear_tanh(obs_e, W, jax.random.key(12)), _linear_tanh(obs_b, w_b, jax.random.key(13))
    net, mix, _ = bc.train(
        CFG, np.concatenate([obs_e, obs_b]), np.concatenate([act_e, act_b]), jax.random.key(14)
    )
    _, only_e, _ = bc.train(CFG, np.concatenate([obs_e, obs_e]), np.concatenate([act_e, act_e]), jax.random.key(14))
    test_e = _states(jax.random.key(15), 256, hi=-0.2)
    test_b = _states(jax.random.key(16), 256, lo=0.2)
    mix_err_e = np.abs(net.mode(mix, test_e) - _linear_tanh(test_e, W)).mean()
    mix_err_b = np.abs(net.mode(mix, test_b) - _linear_tanh(test_b, w_b)).mean()
    only_err_b = np.abs(net.mode(only_e, test_b) - _linear_tanh(test_b, w_b)).mean()
    assert mix_err_e < 0.05 and mix_err_b < 0.05, (mix_err_e, mix_err_b)
    assert only_err_b > 0.3, only_err_b  # BC(pi_E) alone knows nothing of B's behaviour


def test_loss_is_tanh_gaussian_nll_with_clipped_actions():
    cfg = BCConfig(hidden=(8,), action_eps=1e-3)
    obs = jnp.array([[0.0, 1.0], [2.0, -1.0], [1.0, 0.0]])
    actions = jnp.array([[1.0], [-1.0], [0.3]])  # the bounds are clipped, not infinite
    state = jax.jit(lambda k: bc.init(cfg, obs, actions, k))(jax.random.key(0))
    loss = jax.jit(lambda p: bc.loss(cfg, p, obs, actions))
    value, metrics = loss(state.params)
    network = bc.make_network(cfg, 2, 1)
    mean, log_std = jax.jit(network.distribution)(state.params, obs)
    pre = jnp.arctanh(jnp.array([[0.999], [-0.999], [0.3]]))
    np.testing.assert_allclose(value, -jnp.mean(tanh_gaussian_log_prob(pre, mean, log_std)), rtol=1e-5)
    assert np.isfinite(value) and metrics["bc/loss"] == value
    # One step lowers the loss on that batch; the normaliser stays fixed.
    new, _ = jax.jit(lambda s: bc.update(cfg, s, obs, actions))(state)
    assert loss(new.params)[0] < value
    np.testing.assert_array_equal(new.params.normalizer.mean, state.params.normalizer.mean)


def test_constant_coordinates_are_centred_not_scaled():
    obs = jnp.array([[0.0, 5.0], [2.0, 5.0], [4.0, 5.0]])
    stats = bc.fit_normalizer(BCConfig(), obs)
    np.testing.assert_allclose(stats.mean, [2.0, 5.0], rtol=1e-6)
    np.testing.assert_allclose(stats.std, [np.sqrt(8 / 3), 1.0], rtol=1e-5)
    ident = bc.fit_normalizer(BCConfig(normalize_obs=False), obs)
    np.testing.assert_array_equal(ident.mean, [0.0, 0.0])
    np.testing.assert_array_equal(ident.std, [1.0, 1.0])


def test_init_and_step_vmap_over_seeds():
    cfg = BCConfig(hidden=(8,), batch_size=4)
    obs, actions = jnp.ones((10, 3)), jnp.zeros((10, 2))
    keys = jax.random.split(jax.random.key(0), 3)
    states = jax.vmap(lambda k: bc.init(cfg, obs, actions, k))(keys)
    states, m = jax.jit(jax.vmap(lambda s, k: bc.step(cfg, s, obs, actions, k, 5)))(states, keys)
    assert m["bc/loss"].shape == (3,) and np.all(np.asarray(states.step) == 5)


def test_train_seeds_gives_each_seed_what_train_gives_it():
    """Two seeds in one vmapped program: each seed's params and metrics are those of `train` alone
    with its key (two chunks of different sizes, so the chunk keys are split alike)."""
    cfg = BCConfig(steps=30, batch_size=16, hidden=(8,), log_every=20)
    obs = _states(jax.random.key(20), 40)
    actions = _linear_tanh(obs, W, jax.random.key(21))
    keys = jax.random.split(jax.random.key(22), 2)
    network, params, metrics = bc.train_seeds(cfg, obs, actions, keys)
    assert network == bc.make_network(cfg, 3, 2)
    for s in range(2):
        _, alone, alone_metrics = bc.train(cfg, obs, actions, keys[s])
        for x, y in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(alone)):
            np.testing.assert_allclose(np.asarray(x)[s], y, rtol=1e-5, atol=1e-6)
        assert set(metrics) == set(alone_metrics)
        for name, value in alone_metrics.items():
            np.testing.assert_allclose(metrics[name][s], value, rtol=1e-5, atol=1e-6, err_msg=name)
    np.testing.assert_array_equal(metrics["bc/step"], [[20, 30], [20, 30]])
    kernel = np.asarray(params.network["params"]["dense_0"]["kernel"])
    assert not np.allclose(kernel[0], kernel[1])  # the seeds differ


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"steps": 0}, "steps"),
        ({"batch_size": -1}, "batch_size"),
        ({"lr": 0.0}, "lr"),
        ({"hidden": ()}, "hidden"),
        ({"hidden": (64, 0)}, "hidden"),
        ({"action_eps": 1.5}, "action_eps"),
        ({"log_every": 0}, "log_every"),
    ],
)
def test_bad_config_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        BCConfig(**kwargs)


def test_bad_data_raises():
    cfg = BCConfig(steps=1, hidden=(4,))
    with pytest.raises(ValueError, match="same rows"):
        bc.train(cfg, np.zeros((5, 3)), np.zeros((4, 2)), jax.random.key(0))
    with pytest.raises(ValueError, match=r"\[N, obs\]"):
        bc.train(cfg, np.zeros((5,)), np.zeros((5, 2)), jax.random.key(0))
    with pytest.raises(ValueError, match=r"\[-1, 1\]"):
        bc.train(cfg, np.zeros((5, 3)), 2.0 * np.ones((5, 2)), jax.random.key(0))
