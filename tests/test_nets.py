"""The critic's two-input first layer is the Dense of the concatenation, only cheaper to
differentiate; SAC picks it where that pays. Policy sampling from given noise."""

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.agents.critic import QEnsemble

OBS, ACT, B = 270, 17, 64  # humanoid's sizes
SPLIT, CONCAT = QEnsemble(split_input=True), QEnsemble(split_input=False)


def _inputs():
    k_obs, k_act = jax.random.split(jax.random.key(3))
    return jax.random.normal(k_obs, (B, OBS)), jax.random.uniform(k_act, (B, ACT), minval=-1.0, maxval=1.0)


def test_two_input_critic_has_the_concatenated_critics_parameters_and_values():
    obs, action = _inputs()
    params = SPLIT.init(jax.random.key(0), obs, action)
    concatenated = CONCAT.init(jax.random.key(0), obs, action)
    # Same tree, shapes and initial values: checkpoints and seeds mean the same with either input.
    jax.tree_util.tree_map(np.testing.assert_array_equal, params, concatenated)
    np.testing.assert_allclose(SPLIT.apply(params, obs, action), CONCAT.apply(params, obs, action), rtol=1e-5, atol=1e-5)
    grad = lambda q: jax.grad(lambda a: jnp.sum(jnp.min(q.apply(params, obs, a), axis=-1)))(action)
    np.testing.assert_allclose(grad(SPLIT), grad(CONCAT), rtol=1e-4, atol=1e-6)


def test_action_gradient_skips_the_observation_rows():
    obs, action = _inputs()
    params = SPLIT.init(jax.random.key(0), obs, action)

    def flops(q):
        f = jax.jit(jax.grad(lambda a: jnp.sum(jnp.min(q.apply(params, obs, a), axis=-1))))
        cost = f.lower(action).compile().cost_analysis()
        return (cost[0] if isinstance(cost, list) else cost)["flops"]

    # Forward + backward to the input: the first layer's backward is B x 256 x ACT, not x (OBS + ACT).
    saved = 2 * 2 * B * 256 * OBS  # 2 critics, 2 FLOPs per multiply-add
    assert flops(CONCAT) - flops(SPLIT) >= 0.9 * saved


def test_sac_splits_the_critic_input_for_wide_observations_only():
    from guitar_jax.agents import sac

    cfg = sac.SACConfig(batch_size=8, grad_steps=1, hidden=(16, 16))
    assert sac.make_learning(cfg, 270, 17).critic.split_input  # humanoid: split was 6% faster
    assert not sac.make_learning(cfg, 27, 8).critic.split_input  # ant: concatenated was 10% faster


def test_sample_is_sample_from_noise_of_its_own_normal_draw():
    """SAC draws a call's noise before its scan (sample_from_noise); both paths are one law."""
    from guitar_jax.policy import PolicyNetwork, SDEPolicyNetwork

    obs = jax.random.normal(jax.random.key(1), (5, 3))
    key = jax.random.key(2)
    for net in (PolicyNetwork(3, 2, (8,)), SDEPolicyNetwork(3, 2, (8,))):
        params = net.init(jax.random.key(0))
        action, log_prob = net.sample(params, obs, key)
        noise = jax.random.normal(key, (5, 2))
        action_n, log_prob_n = net.sample_from_noise(params, obs, noise)
        np.testing.assert_allclose(action, action_n, rtol=1e-6)
        np.testing.assert_allclose(log_prob, log_prob_n, rtol=1e-6)
        assert action.shape == (5, 2) and log_prob.shape == (5,)
