"""Brax's own PPO trainer runs on our env unchanged: the env is a brax.envs.base.Env."""

import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.brax_compat import install_brax_shim


@pytest.mark.slow
def test_brax_ppo_train_runs_on_our_env():
    install_brax_shim()
    from brax.training.agents.ppo import train as ppo

    env = gj.make_env("pointmass")
    evals = []
    _, params, metrics = ppo.train(
        environment=env, num_timesteps=40_960, episode_length=env.episode_length, num_envs=32, batch_size=32,
        num_minibatches=4, unroll_length=10, num_updates_per_batch=2, num_evals=3, learning_rate=3e-3,
        entropy_cost=1e-3, discounting=0.95, reward_scaling=1.0, normalize_observations=True, seed=0,
        progress_fn=lambda step, m: evals.append((step, float(m["eval/episode_reward"]))),
    )
    steps, returns = zip(*evals)
    assert steps[-1] >= 40_960 and len(evals) == 3
    assert np.all(np.isfinite(returns))
    assert params is not None and "eval/episode_reward" in metrics
