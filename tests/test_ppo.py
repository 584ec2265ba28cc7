"""PPO: learns the pointmass, vmaps over seeds exactly, relabels rollouts, rejects bad input at make."""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.agents import ppo
from guitar_jax.envs.wrapper import TrainEnv

from agent_helpers import make_evaluator, pointmass_reward, random_return

# Observation normalisation is off here: on this unbounded plane early policies drift far, and
# statistics over that drift hurt (Brax's own PPO, same settings, 256k steps: -70 with
# normalisation, -26 without). SAC's test covers the normaliser.
CFG = ppo.PPOConfig(
    unroll_length=10,
    num_unrolls=4,
    num_minibatches=8,
    num_updates_per_batch=4,
    gamma=0.95,
    reward_scale=1.0,
    policy_hidden=(64, 64),
    value_hidden=(64, 64),
    learning_rate=3e-4,
    entropy_cost=1e-3,
    clip_epsilon=0.2,
    normalize_observations=False,
)
NUM_ENVS = 64


@pytest.fixture(scope="module")
def setup():
    env = gj.make_env("pointmass")
    agent = ppo.make(CFG, TrainEnv(env, num_envs=NUM_ENVS))
    return env, agent, jax.jit(agent.step), jax.jit(agent.init)


@pytest.mark.slow
def test_ppo_learns_pointmass(setup):
    env, agent, step, init = setup
    evaluate = make_evaluator(env, agent.network)
    rand = random_return(env, jax.random.key(7))
    state = init(jax.random.key(0))
    t0 = time.perf_counter()
    for _ in range(100):  # 256,000 env steps, 3,200 minibatch updates
        state, metrics = step(state)
    after = float(evaluate(agent.policy(state), jax.random.key(1)))
    print(f"PPO pointmass: random {rand:.1f}, trained {after:.1f} ({int(state.env_steps)} env steps, "
          f"{time.perf_counter() - t0:.1f} s incl. compile)")
    # A random policy scores about -130; reaching and holding the target scores above -25.
    assert after > -50.0 and after > 0.4 * rand, (rand, after)
    assert int(state.updates) == 100 * CFG.num_minibatches * CFG.num_updates_per_batch


@pytest.mark.slow
def test_vmap_over_seeds_matches_separate_runs(setup):
    _, agent, step, init = setup
    keys = jax.random.split(jax.random.key(3), 4)
    states, vmetrics = jax.jit(jax.vmap(agent.step))(jax.vmap(agent.init)(keys))
    for i, key in enumerate(keys):
        state, metrics = step(init(key))
        pick = lambda tree: jax.tree_util.tree_map(lambda x: x[i], tree)
        # The rollout ran on the initial weights: the same to float rounding.
        np.testing.assert_allclose(states.env_state.obs[i], state.env_state.obs, rtol=1e-5, atol=1e-6)
        for name in ("train/policy_loss", "train/value_loss", "train/entropy", "train/reward"):
            np.testing.assert_allclose(vmetrics[name][i], metrics[name], rtol=1e-3, atol=1e-6, err_msg=name)
        # Weights after 32 Adam steps: batched and single matmuls round differently and Adam's
        # first steps move a weight by about +-lr even for a rounding-level gradient.
        for a, b in zip(jax.tree_util.tree_leaves(pick((states.policy, states.value))),
                        jax.tree_util.tree_leaves((state.policy, state.value))):
            np.testing.assert_allclose(a, b, rtol=1e-3, atol=2 * CFG.learning_rate)


@pytest.fixture(scope="module")
def small():
    """A small PPO (8 envs, learner_envs=3, auto_reset "pool", the GPU default: its pending states
    ride in the scanned env state) whose rewards are relabelled by pointmass_reward with scale 0,
    shift 3 and reward_scale 2: its jitted init, step and step_with_samples. Two tests check other
    properties of these programs (relabelling; the learner samples), so each compiles once."""
    venv = TrainEnv(gj.make_env("pointmass"), num_envs=8, learner_envs=3, auto_reset="pool")
    cfg = ppo.PPOConfig(unroll_length=5, num_unrolls=2, num_minibatches=4, policy_hidden=(16,), value_hidden=(16,),
                        reward_scale=2.0)
    agent = ppo.make(cfg, venv, pointmass_reward, {"scale": jnp.float32(0.0), "shift": jnp.float32(3.0)},
                     learner_envs=3)
    return venv, cfg, agent, jax.jit(agent.init), jax.jit(agent.step), jax.jit(agent.step_with_samples)


@pytest.mark.slow
def test_reward_fn_relabels_rollouts(small):
    _, _, agent, init, step, _ = small
    # Tracing only (no MJX compile): the relabelled mean reward is shift * reward_scale.
    out = jax.eval_shape(agent.step, jax.eval_shape(agent.init, jax.random.key(0)))
    assert out[1]["train/reward"].shape == ()
    state, metrics = step(init(jax.random.key(0)))
    np.testing.assert_allclose(metrics["train/reward"], 6.0, rtol=1e-6)


def test_bad_sizes_fail_at_make():
    venv = TrainEnv(gj.make_env("pointmass"), num_envs=6)
    with pytest.raises(ValueError, match=r"num_minibatches=7 .* 1 \* 6 = 6 unrolls"):
        ppo.make(ppo.PPOConfig(unroll_length=5, num_unrolls=1, num_minibatches=7), venv)
    wrong = lambda p, obs, a, nobs: jnp.zeros((obs.shape[0], 2))
    with pytest.raises(ValueError, match=r"shape \[N\] = \(30,\).*got \(30, 2\)"):
        ppo.make(ppo.PPOConfig(unroll_length=5, num_unrolls=1, num_minibatches=3), venv, wrong, {})
    with pytest.raises(ValueError, match="gae_lambda"):
        ppo.make(ppo.PPOConfig(gae_lambda=1.5), venv)
    with pytest.raises(ValueError, match="activation must be one of relu, swish, tanh, got 'gelu'"):
        ppo.make(ppo.PPOConfig(activation="gelu"), venv)
    # Minibatches are whole unrolls: 5 divides the 30 transitions but not the 6 unrolls.
    with pytest.raises(ValueError, match=r"num_minibatches=5 .* 1 \* 6 = 6 unrolls"):
        ppo.make(ppo.PPOConfig(unroll_length=5, num_unrolls=1, num_minibatches=5), venv)


@pytest.mark.slow
def test_learner_envs_return_their_samples(small):
    """learner_envs=L: step_with_samples returns the (s, a) of the last L envs in [unroll, time, env]
    order, so the first L rows are those envs' observations before the step; actions lie in [-1, 1];
    `step` is the same step without them (equal states, equal metrics)."""
    venv, cfg, agent, init, step, step_with_samples = small
    state = init(jax.random.key(0))
    new, metrics, samples = step_with_samples(state)
    assert samples.obs.shape == (2 * 5 * 3, venv.observation_size)
    assert samples.action.shape == (2 * 5 * 3, venv.action_size)
    np.testing.assert_array_equal(samples.obs[:3], state.env_state.obs[-3:])
    assert float(jnp.max(jnp.abs(samples.action))) <= 1.0
    plain, plain_metrics = step(state)
    for a, b in zip(jax.tree.leaves(plain.policy), jax.tree.leaves(new.policy)):
        np.testing.assert_array_equal(a, b)
    assert set(plain_metrics) == set(metrics)
    with pytest.raises(ValueError, match=r"learner_envs must lie in \[0, num_envs=8\], got 9"):
        ppo.make(cfg, venv, learner_envs=9)
