"""SAC: learns the pointmass from relabelled rewards, swaps reward params without recompiling,
vmaps over seeds exactly, and rejects bad input at make."""

import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.agents import replay, sac
from guitar_jax.types import Transition
from guitar_jax.envs.wrapper import TrainEnv

from agent_helpers import make_evaluator, pointmass_reward, random_return

CFG = sac.SACConfig(
    buffer_size=40_960,
    batch_size=128,
    train_freq=8,
    grad_steps=16,
    learning_starts=1024,
    hidden=(64, 64),
    learning_rate=1e-3,
    lr_schedule="constant",
    gamma=0.95,
)
NUM_ENVS = 16
TRACES = {"reward_fn": 0}


def counted_reward(params, obs, action, next_obs):
    TRACES["reward_fn"] += 1  # a Python side effect: runs only when the step is (re)traced
    return pointmass_reward(params, obs, action, next_obs)


@pytest.fixture(scope="module")
def setup():
    env = gj.make_env("pointmass")
    venv = TrainEnv(env, num_envs=NUM_ENVS)
    params = {"scale": jnp.float32(1.0), "shift": jnp.float32(0.0)}
    agent = sac.make(CFG, venv, counted_reward, params)
    return env, agent, jax.jit(agent.step), jax.jit(agent.init)


@pytest.mark.slow
def test_sac_learns_pointmass_and_swaps_reward_params(setup):
    env, agent, step, init = setup
    evaluate = make_evaluator(env, agent.network)
    rand = random_return(env, jax.random.key(7))
    state = init(jax.random.key(0))
    before = float(evaluate(agent.policy(state), jax.random.key(1)))
    t0 = time.perf_counter()
    for _ in range(240):  # 30,720 env steps, 3,680 gradient steps
        state, metrics = step(state)
    after = float(evaluate(agent.policy(state), jax.random.key(1)))
    print(f"SAC pointmass: random {rand:.1f}, init {before:.1f}, trained {after:.1f} "
          f"({int(state.env_steps)} env steps, {time.perf_counter() - t0:.1f} s incl. compile)")
    # A random policy scores about -130; reaching and holding the target scores above -25.
    assert after > -30.0 and after > 0.3 * rand, (rand, before, after)
    # The first update comes in the step that brings env_steps to learning_starts.
    assert int(state.learner.grad_steps) == (240 - CFG.learning_starts // (CFG.train_freq * NUM_ENVS) + 1) * CFG.grad_steps
    assert int(metrics["train/grad_steps"]) == int(state.learner.grad_steps)  # lets a NaN check skip placeholders

    # Relabelling uses state.reward_params at every gradient step; new values do not retrace.
    traces = TRACES["reward_fn"]
    state = state.replace(reward_params={"scale": jnp.float32(0.0), "shift": jnp.float32(3.0)})
    state, metrics = step(state)
    np.testing.assert_allclose(metrics["train/reward"], 3.0 * CFG.reward_scale, rtol=1e-6)
    assert TRACES["reward_fn"] == traces


@pytest.mark.slow
def test_vmap_over_seeds_matches_separate_runs(setup):
    _, agent, step, init = setup
    keys = jax.random.split(jax.random.key(3), 4)
    # Up to and including the first step with gradient updates (env_steps == learning_starts).
    n_steps = CFG.learning_starts // (CFG.train_freq * NUM_ENVS)
    vstep = jax.jit(jax.vmap(agent.step))
    states = jax.vmap(agent.init)(keys)
    for _ in range(n_steps):
        states, vmetrics = vstep(states)
    assert int(states.learner.grad_steps[0]) == CFG.grad_steps
    for i, key in enumerate(keys):
        state = init(key)
        for _ in range(n_steps):
            state, metrics = step(state)
        pick = lambda tree: jax.tree_util.tree_map(lambda x: x[i], tree)
        # Experience and statistics: the same to float rounding.
        for a, b in zip(jax.tree_util.tree_leaves(pick(states.replay)), jax.tree_util.tree_leaves(state.replay)):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(pick(states.learner.policy.normalizer.mean), state.learner.policy.normalizer.mean,
                                   rtol=1e-6, atol=1e-6)
        for name in ("train/critic_loss", "train/actor_loss", "train/q", "train/alpha", "train/episode_return"):
            np.testing.assert_allclose(vmetrics[name][i], metrics[name], rtol=1e-3, err_msg=name)
        # Weights after 16 Adam steps: batched and single matmuls round differently, and Adam's
        # first steps move a weight by about +-lr whatever the size of its gradient, so a
        # gradient at rounding level (a nearly dead ReLU) can differ by up to ~lr per step.
        for a, b in zip(jax.tree_util.tree_leaves(pick(states.learner)), jax.tree_util.tree_leaves(state.learner)):
            np.testing.assert_allclose(a, b, rtol=1e-3, atol=2 * CFG.learning_rate)


def test_bad_reward_fn_shape_fails_at_make():
    venv = TrainEnv(gj.make_env("pointmass"), num_envs=4)
    wrong = lambda p, obs, a, nobs: jnp.zeros((obs.shape[0], 1))
    with pytest.raises(ValueError, match=r"shape \[N\] = \(128,\).*got \(128, 1\)"):
        sac.make(CFG, venv, wrong, {})
    with pytest.raises(ValueError, match="failed to trace"):
        sac.make(CFG, venv, lambda p, obs, a, nobs: obs @ jnp.ones((7,)), {})
    with pytest.raises(ValueError, match="buffer_size=100"):
        sac.make(sac.SACConfig(buffer_size=100, train_freq=64), venv)
    with pytest.raises(ValueError, match="tau"):
        sac.make(sac.SACConfig(tau=0.0), venv)
    with pytest.raises(ValueError, match="reward_params"):
        sac.make(CFG, venv, None, {"scale": 1.0})


def random_buffer(seed: int, obs_size: int, act_size: int, n: int = 512) -> replay.ReplayBuffer:
    """A full replay buffer of n random transitions (normal obs, uniform actions in [-1, 1])."""
    k = jax.random.split(jax.random.key(seed), 4)
    data = Transition(obs=jax.random.normal(k[0], (n, obs_size)),
                      action=jax.random.uniform(k[1], (n, act_size), minval=-1, maxval=1),
                      reward=jax.random.normal(k[2], (n,)), discount=jnp.ones((n,)),
                      next_obs=jax.random.normal(k[3], (n, obs_size)), truncation=jnp.zeros((n,)))
    return replay.insert(replay.init(n, obs_size, act_size), data)


@pytest.mark.slow
def test_actor_reads_the_critics_from_before_or_after_their_update():
    """actor_uses_updated_critic=False (Brax) steps the actor against the critics the step began
    with; True (SB3) against the critics after this step's update. So False, started from the
    critics True ends its critic step with, must take True's actor step exactly."""
    obs_size, act_size = 5, 2
    buffer = random_buffer(11, obs_size, act_size)
    cfg = dict(batch_size=64, grad_steps=1, hidden=(16, 16), lr_schedule="constant", learning_rate=1e-2)
    before = sac.make_learning(sac.SACConfig(actor_uses_updated_critic=False, **cfg), obs_size, act_size)
    after = sac.make_learning(sac.SACConfig(actor_uses_updated_critic=True, **cfg), obs_size, act_size)
    learner = before.init(jax.random.key(0))
    key = jax.random.key(5)
    from_before, _ = before.update(learner, buffer, None, key)
    from_after, _ = after.update(learner, buffer, None, key)
    leaves = jax.tree_util.tree_leaves
    for a, b in zip(leaves((from_before.q, from_before.target_q, from_before.log_alpha)),
                    leaves((from_after.q, from_after.target_q, from_after.log_alpha))):
        np.testing.assert_array_equal(a, b)  # the critic and temperature steps ignore the switch
    moved = [float(jnp.max(jnp.abs(a - b))) for a, b in
             zip(leaves(from_before.policy.network), leaves(from_after.policy.network))]
    assert max(moved) > 1e-6, moved  # the switch changes the actor's step
    shifted, _ = before.update(learner.replace(q=from_after.q), buffer, None, key)
    for a, b in zip(leaves(shifted.policy.network), leaves(from_after.policy.network)):
        np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-7)
