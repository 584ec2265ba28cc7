"""gSDE: the state-dependent Gaussian against numbers worked out by hand, noise held fixed within
a collection call, policy files round-trip, and SAC with gSDE learns the pointmass."""

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.agents import sac
from guitar_jax.policy import SDEPolicyNetwork, load_policy, save_policy
from guitar_jax.envs.wrapper import TrainEnv

from agent_helpers import make_evaluator, random_return
from test_sac import CFG, NUM_ENVS


def _tiny_policy():
    """obs 2 -> one hidden layer of 2 -> act 1, with hand-set weights."""
    net = SDEPolicyNetwork(obs_size=2, action_size=1, hidden=(2,), log_std_init=-1.0, clip_mean=2.0)
    params = net.init(jax.random.key(0))
    w = {"dense_0": {"kernel": jnp.array([[1.0, 0.0], [0.0, -1.0]]), "bias": jnp.zeros(2)},
         "dense_1": {"kernel": jnp.array([[3.0], [1.0]]), "bias": jnp.array([0.5])},
         "log_std": jnp.log(jnp.array([[0.5], [2.0]]))}
    return net, params.replace(network={"params": w})


def test_state_dependent_gaussian_by_hand():
    net, params = _tiny_policy()
    # Normaliser at init is the identity. obs (1, -2): latent relu(1, 2) = (1, 2);
    # mean = 3*1 + 1*2 + 0.5 = 5.5 -> clipped to 2; variance = 1^2*0.5^2 + 2^2*2^2 + 1e-6 = 16.25 + 1e-6.
    mean, log_std = net.distribution(params, jnp.array([[1.0, -2.0]]))
    np.testing.assert_allclose(mean, [[2.0]], rtol=1e-6)
    np.testing.assert_allclose(jnp.exp(2 * log_std), [[16.25 + 1e-6]], rtol=1e-6)
    # obs (-1, 0): latent (0, 0) -> no exploration beyond epsilon, mean = 0.5.
    mean, log_std = net.distribution(params, jnp.array([[-1.0, 0.0]]))
    np.testing.assert_allclose(mean, [[0.5]], rtol=1e-6)
    np.testing.assert_allclose(jnp.exp(2 * log_std), [[1e-6]], rtol=1e-4)
    # A fixed noise matrix W = (0.1, -0.2): action tanh(2 + 1*0.1 + 2*(-0.2)) = tanh(1.7).
    a = net.sample_with(params, jnp.array([[1.0, -2.0]]), jnp.array([[[0.1], [-0.2]]]))
    np.testing.assert_allclose(a, [[np.tanh(1.7)]], rtol=1e-6)
    np.testing.assert_allclose(net.mode(params, jnp.array([[1.0, -2.0]])), [[np.tanh(2.0)]], rtol=1e-6)


def test_exploration_matrices_have_the_parameter_std():
    net, params = _tiny_policy()
    w = net.exploration_matrices(params, jax.random.key(3), 20_000)
    assert w.shape == (20_000, 2, 1)
    np.testing.assert_allclose(jnp.std(w, axis=0)[:, 0], [0.5, 2.0], rtol=0.03)


def test_sde_policy_file_round_trips(tmp_path):
    net, params = _tiny_policy()
    save_policy(tmp_path / "p.msgpack", net, params)
    net2, params2, _ = load_policy(tmp_path / "p.msgpack")
    assert net2 == net
    obs = jnp.array([[1.0, -2.0], [0.3, 0.7]])
    np.testing.assert_array_equal(net2.distribution(params2, obs)[1], net.distribution(params, obs)[1])


GSDE_CFG = dataclasses.replace(CFG, gsde=True)


@pytest.fixture(scope="module")
def gsde_agent():
    env = gj.make_env("pointmass")
    venv = TrainEnv(env, num_envs=NUM_ENVS)
    agent = sac.make(GSDE_CFG, venv)
    return env, agent, jax.jit(agent.step)


@pytest.mark.slow
def test_collection_holds_one_noise_matrix_per_env_for_a_call():
    # With a 4-wide latent and 2 actions, pre-tanh residuals atanh(a_t) - mean(s_t) = z(s_t) @ W
    # over 16 steps of one env are 32 equations in W's 8 entries: they fit exactly only if W
    # stayed the same for the whole call (fresh noise every step leaves a large residual).
    env = gj.make_env("pointmass")
    venv = TrainEnv(env, num_envs=2)
    cfg = dataclasses.replace(GSDE_CFG, hidden=(4,), learning_starts=0, train_freq=16, gsde_log_std_init=-1.0)
    agent = sac.make(cfg, venv)
    state = agent.init(jax.random.key(0))
    new, _ = jax.jit(agent.step)(state)
    net, policy = agent.network, agent.policy(state)  # the collecting policy (before updates)
    tr = new.replay.data
    per_env = lambda x: np.asarray(x[: cfg.train_freq * 2]).reshape(cfg.train_freq, 2, -1)
    obs, act = per_env(tr.obs), per_env(tr.action)
    for b in range(2):
        latent, mean, _ = net._forward(policy, jnp.asarray(obs[:, b]))
        resid = np.arctanh(np.clip(act[:, b], -1 + 1e-6, 1 - 1e-6)) - np.asarray(mean)
        w, *_ = np.linalg.lstsq(np.asarray(latent), resid, rcond=None)
        fit = np.asarray(latent) @ w - resid
        assert np.abs(fit).max() < 1e-3 * max(1.0, np.abs(resid).max()), (b, np.abs(fit).max())
        assert np.abs(resid).max() > 1e-2  # there was exploration noise to fit


@pytest.mark.slow
def test_sac_with_gsde_learns_pointmass(gsde_agent):
    env, agent, step = gsde_agent
    evaluate = make_evaluator(env, agent.network)
    rand = random_return(env, jax.random.key(7))
    state = jax.jit(agent.init)(jax.random.key(0))
    t0 = time.perf_counter()
    for _ in range(240):  # as test_sac: 30,720 env steps
        state, metrics = step(state)
    after = float(evaluate(agent.policy(state), jax.random.key(1)))
    print(f"SAC+gSDE pointmass: random {rand:.1f}, trained {after:.1f} ({time.perf_counter() - t0:.1f} s)")
    assert np.isfinite(float(metrics["train/critic_loss"]))
    assert after > -30.0 and after > 0.3 * rand, (rand, after)


@pytest.mark.slow
def test_learner_episodes_hold_the_noise_as_the_collector():
    # The discriminator's learner samples come from the SAC collector's behaviour: with gSDE one
    # noise matrix per episode held for train_freq steps, then a new one. Same least-squares
    # check as above: each 16-step window fits one W exactly, two windows together do not.
    from guitar_jax.config import load_config
    from guitar_jax.irl import discriminator as disc_lib

    env = gj.make_env("pointmass")
    cfg = load_config("guitar", "pointmass", "cpu", {
        "solver": "sac", "sac.gsde": True, "sac.hidden": [4], "sac.train_freq": 16, "sac.gsde_log_std_init": -1.0,
        "num_envs": 2, "learner_trajectories": 2, "sac.buffer_size": 4096})
    expert = disc_lib.Batch(obs=jnp.zeros((8, env.observation_size)), action=jnp.zeros((8, env.action_size)))
    algo = gj.irl.make(cfg, env, expert)
    state = algo.init(jax.random.key(0))
    policy = algo.policy(state)
    batch = jax.jit(algo.learner_rollout)(policy, jax.random.key(5))
    horizon = env.episode_length
    obs = np.asarray(batch.obs).reshape(horizon, 2, -1)[:, 0]
    act = np.asarray(batch.action).reshape(horizon, 2, -1)[:, 0]
    latent, mean, _ = algo.network._forward(policy, jnp.asarray(obs))
    latent = np.asarray(latent)
    resid = np.arctanh(np.clip(act, -1 + 1e-6, 1 - 1e-6)) - np.asarray(mean)

    def misfit(rows):
        w, *_ = np.linalg.lstsq(latent[rows], resid[rows], rcond=None)
        return np.abs(latent[rows] @ w - resid[rows]).max()

    scale = max(1.0, np.abs(resid).max())
    assert np.abs(resid).max() > 1e-2  # there was exploration noise to fit
    for start in (0, 16, 32):
        assert misfit(slice(start, start + 16)) < 1e-3 * scale, start
    assert misfit(slice(8, 24)) > 1e-2, "noise did not change at step 16"


def _noise_misfit(latent: np.ndarray, resid: np.ndarray) -> float:
    """Largest residual of the least-squares W with resid = latent @ W: ~0 iff one W made them."""
    w, *_ = np.linalg.lstsq(latent, resid, rcond=None)
    return float(np.abs(latent @ w - resid).max())


@pytest.mark.slow
def test_paper_preset_holds_each_noise_matrix_for_sb3s_window():
    # SB3's SAC with use_sde and sde_sample_freq=-1 redraws the matrix when each rollout starts,
    # i.e. every train_freq (64, Table 1) steps of its one env. The paper preset's collector must
    # do the same: the 64 steps of a call fit one W, a 64-step window across two calls does not
    # (it would, were the matrix kept across calls; a call's own steps would not, were it redrawn
    # more often; and 16 envs x 4 steps, the old preset, hold it for 4 steps of each env).
    from guitar_jax.config import load_config

    paper = load_config("guitar", "pointmass", "paper")
    window, num_envs = paper.sac.train_freq, paper.num_envs
    assert (window, num_envs) == (64, 1)
    cfg = dataclasses.replace(paper.sac, hidden=(4,), learning_starts=0, buffer_size=4 * window,
                              gsde_log_std_init=-1.0)
    agent = sac.make(cfg, TrainEnv(gj.make_env("pointmass"), num_envs=num_envs))
    step = jax.jit(agent.step)
    state = agent.init(jax.random.key(0))
    latents, resids = [], []
    for _ in range(2):
        policy = agent.policy(state)  # the policy that collects this call
        state, _ = step(state)
        start = int(state.env_steps) - window
        obs = np.asarray(state.replay.data.obs[start:start + window])
        act = np.asarray(state.replay.data.action[start:start + window])
        latent, mean, _ = agent.network._forward(policy, jnp.asarray(obs))
        latents.append(np.asarray(latent))
        resids.append(np.arctanh(np.clip(act, -1 + 1e-6, 1 - 1e-6)) - np.asarray(mean))
    latent, resid = np.concatenate(latents), np.concatenate(resids)
    scale = max(1.0, np.abs(resid).max())
    assert np.abs(resid).max() > 1e-2  # there was exploration noise to fit
    for start in (0, window):
        assert _noise_misfit(latent[start:start + window], resid[start:start + window]) < 1e-3 * scale, start
    half = window // 2
    assert _noise_misfit(latent[half:half + window], resid[half:half + window]) > 1e-2, "noise kept across calls"
