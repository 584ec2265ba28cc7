"""TD3+BC: its losses against hand-worked numbers, the delayed actor and target updates, BC
pretraining that ignores the critics, learning the pointmass online, vmap over seeds, and the
errors of bad input."""

import time

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

import guitar_jax as gj
from guitar_jax.agents import replay, td3bc
from guitar_jax.policy import DeterministicPolicyNetwork, load_policy, save_policy
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.types import Transition

from agent_helpers import make_evaluator, pointmass_reward

CFG = td3bc.TD3BCConfig(
    buffer_size=40_960,
    batch_size=128,
    train_freq=8,
    grad_steps=16,
    learning_starts=1024,
    hidden=(64, 64),
    actor_lr=1e-3,
    critic_lr=1e-3,
    gamma=0.95,
)
NUM_ENVS = 16
TRACES = {"reward_fn": 0}


def counted_reward(params, obs, action, next_obs):
    TRACES["reward_fn"] += 1  # a Python side effect: runs only when the step is (re)traced
    return pointmass_reward(params, obs, action, next_obs)


def random_data(seed: int, obs_size: int, act_size: int, n: int = 512) -> Transition:
    """n random transitions: normal obs, actions tanh(obs @ W) (a function of obs, so BC can fit it)."""
    k = jax.random.split(jax.random.key(seed), 4)
    obs = 2.0 + 3.0 * jax.random.normal(k[0], (n, obs_size))  # not standardised: the normaliser must act
    w = jax.random.normal(k[1], (obs_size, act_size)) / 3.0
    return Transition(obs=obs, action=jnp.tanh((obs - 2.0) @ w), reward=jax.random.normal(k[2], (n,)),
                      discount=jnp.ones((n,)), next_obs=jax.random.normal(k[3], (n, obs_size)),
                      truncation=jnp.zeros((n,)))


def full_buffer(data: Transition) -> replay.ReplayBuffer:
    n, obs_size = data.obs.shape
    return replay.insert(replay.init(n, obs_size, data.action.shape[1]), data)


# --- the losses, by hand ----------------------------------------------------------------------


def test_target_smoothing_noise_is_scaled_clipped_and_the_action_kept_in_bounds():
    # 0.2 * [1, -3, 0.5] = [0.2, -0.6, 0.1] -> clipped to [0.2, -0.5, 0.1]; 0.9 + 0.2 = 1.1 -> 1.
    a = td3bc.smoothed_target_action(jnp.array([0.9, -0.2, 0.0]), jnp.array([1.0, -3.0, 0.5]), 0.2, 0.5)
    np.testing.assert_allclose(a, [1.0, -0.7, 0.1], rtol=1e-6)


def test_critic_target_takes_the_min_of_the_twins_and_masks_terminations():
    next_q = jnp.array([3.0, 2.0])
    np.testing.assert_allclose(td3bc.td3_target(jnp.float32(1.0), jnp.float32(1.0), next_q, 0.99), 1 + 0.99 * 2.0)
    np.testing.assert_allclose(td3bc.td3_target(jnp.float32(1.0), jnp.float32(0.0), next_q, 0.99), 1.0)
    grad = jax.grad(lambda q: td3bc.td3_target(jnp.float32(1.0), jnp.float32(1.0), q, 0.99))(next_q)
    np.testing.assert_array_equal(grad, [0.0, 0.0])  # a fixed regression target


def test_twin_critic_loss_sums_one_mse_per_critic():
    q = jnp.array([[1.0, 2.0], [3.0, 4.0]])
    # critic 1: (1 - 1.5)^2, (3 - 3)^2 -> 0.125; critic 2: (2 - 1.5)^2, (4 - 3)^2 -> 0.625.
    np.testing.assert_allclose(td3bc.twin_critic_loss(q, jnp.array([1.5, 3.0])), 0.75, rtol=1e-6)


def test_actor_loss_lambda_normalises_q_and_stops_its_gradient():
    q1 = jnp.array([2.0, -4.0])
    pi, a = jnp.array([[0.5], [0.0]]), jnp.array([[0.0], [0.5]])
    # lambda = 2.5 / mean(|2|, |-4|) = 2.5 / 3; -lambda * mean(q1) = 2.5 / 3; mse = (0.25 + 0.25) / 2.
    loss, aux = td3bc.actor_loss(q1, pi, a, 2.5, 1.0)
    np.testing.assert_allclose(aux["lambda"], 2.5 / 3, rtol=1e-6)
    np.testing.assert_allclose(aux["bc_mse"], 0.25, rtol=1e-6)
    np.testing.assert_allclose(loss, 2.5 / 3 + 0.25, rtol=1e-6)
    # d loss / d q1 = -lambda / B for both entries: no term through lambda's mean|Q|.
    grad = jax.grad(lambda q: td3bc.actor_loss(q, pi, a, 2.5, 1.0)[0])(q1)
    np.testing.assert_allclose(grad, [-2.5 / 6, -2.5 / 6], rtol=1e-6)
    np.testing.assert_allclose(jax.grad(lambda p: td3bc.actor_loss(q1, p, a, 2.5, 1.0)[0])(pi), [[0.5], [-0.5]])
    # alpha 0: pure BC, no gradient into Q; alpha None with no BC term: TD3's -mean Q.
    bc, aux = td3bc.actor_loss(q1, pi, a, 0.0, 1.0)
    np.testing.assert_allclose(bc, 0.25, rtol=1e-6)
    np.testing.assert_array_equal(jax.grad(lambda q: td3bc.actor_loss(q, pi, a, 0.0, 1.0)[0])(q1), [0.0, 0.0])
    np.testing.assert_allclose(td3bc.actor_loss(q1, pi, a, None, 0.0)[0], 1.0, rtol=1e-6)
    np.testing.assert_allclose(td3bc.actor_loss(q1, pi, a, 2.5, 0.0)[0], 2.5 / 3, rtol=1e-6)


# --- the update's structure -----------------------------------------------------------------


def test_actor_and_targets_move_every_policy_delay_critic_steps():
    obs_size, act_size = 5, 2
    buffer = full_buffer(random_data(1, obs_size, act_size))
    base = dict(batch_size=32, hidden=(16, 16), tau=0.05, actor_lr=1e-2, critic_lr=1e-2)
    learning = td3bc.make_learning(td3bc.TD3BCConfig(grad_steps=4, policy_delay=2, **base), obs_size, act_size)
    learner = learning.init(jax.random.key(0))
    out, metrics = jax.jit(learning.update)(learner, buffer, None, jax.random.key(1))
    count = lambda opt_state: int(optax.tree_utils.tree_get(opt_state, "count"))
    assert (count(out.q_opt), count(out.policy_opt), int(out.grad_steps)) == (4, 2, 4)
    assert np.isfinite(float(metrics["train/actor_loss"])) and float(metrics["train/lambda"]) > 0

    # One delayed round (2 critic steps, then the actor): each target is one Polyak step from its
    # initial copy toward the weights after the round.
    one = td3bc.make_learning(td3bc.TD3BCConfig(grad_steps=2, policy_delay=2, **base), obs_size, act_size)
    out, _ = jax.jit(one.update)(learner, buffer, None, jax.random.key(1))
    assert (count(out.q_opt), count(out.policy_opt)) == (2, 1)
    leaves = jax.tree_util.tree_leaves
    for target, init, online in [(out.target_q, learner.target_q, out.q),
                                 (out.target_actor, learner.target_actor, out.policy.network)]:
        for t, i, o in zip(leaves(target), leaves(init), leaves(online)):
            np.testing.assert_allclose(t, 0.95 * i + 0.05 * o, rtol=1e-5, atol=1e-7)
    moved = max(float(jnp.max(jnp.abs(o - i))) for o, i in zip(leaves(out.q), leaves(learner.q)))
    assert moved > 1e-3  # the check above is not trivially about unchanged weights


def test_pretrain_bc_fits_the_data_actions_whatever_the_critics():
    obs_size, act_size = 5, 2
    data = random_data(2, obs_size, act_size)
    learning = td3bc.make_learning(td3bc.TD3BCConfig(batch_size=64, hidden=(32, 32), actor_lr=1e-3), obs_size, act_size)
    network = learning.network
    a = learning.init(jax.random.key(0))
    b = a.replace(**{k: getattr(learning.init(jax.random.key(9)), k) for k in ("q", "target_q", "q_opt")})
    pretrain = jax.jit(learning.pretrain, static_argnums=4)
    mse = lambda learner: float(jnp.mean(jnp.square(network.mode(learner.policy, data.obs) - data.action)))
    out_a, metrics = pretrain(a, data, None, jax.random.key(3), 400)
    out_b, _ = pretrain(b, data, None, jax.random.key(3), 400)
    # The Q term is off: other critics (which do train, on the data's rewards) leave the actor as it is.
    for x, y in zip(jax.tree_util.tree_leaves(out_a.policy.network), jax.tree_util.tree_leaves(out_b.policy.network)):
        np.testing.assert_array_equal(x, y)
    assert int(out_a.pretrain_steps) == 400 and int(out_a.grad_steps) == 0
    assert float(metrics["pretrain/lambda"]) == 0.0 and float(metrics["pretrain/critic_loss"]) > 0
    assert mse(out_a) < 0.1 * mse(a), (mse(a), mse(out_a))
    # The normaliser took in the dataset's states (TD3+BC's normalisation by its data).
    np.testing.assert_allclose(out_a.policy.normalizer.mean, jnp.mean(data.obs, 0), rtol=1e-4, atol=1e-4)
    assert int(out_a.policy.normalizer.count) == data.obs.shape[0]


def test_deterministic_policy_explores_with_clipped_noise_and_round_trips(tmp_path):
    network = DeterministicPolicyNetwork(3, 2, (8,), exploration_std=0.5)
    params = network.init(jax.random.key(0))
    obs = jax.random.normal(jax.random.key(1), (4, 3))
    noise = jnp.array([[1.0, -1.0], [10.0, -10.0], [0.0, 0.0], [0.2, 0.4]])
    action, _ = network.sample_from_noise(params, obs, noise)
    np.testing.assert_allclose(action, jnp.clip(network.mode(params, obs) + 0.5 * noise, -1, 1), rtol=1e-6)
    assert np.all(np.abs(action[1]) == 1.0)
    save_policy(tmp_path / "td3.msgpack", network, params)
    loaded, loaded_params, _ = load_policy(tmp_path / "td3.msgpack")
    assert loaded == network
    np.testing.assert_array_equal(loaded.mode(loaded_params, obs), network.mode(params, obs))
    with pytest.raises(TypeError, match="no tanh-Gaussian distribution"):
        network.distribution(params, obs)


# --- online, on the pointmass ---------------------------------------------------------------


@pytest.fixture(scope="module")
def setup():
    env = gj.make_env("pointmass")
    venv = TrainEnv(env, num_envs=NUM_ENVS)
    params = {"scale": jnp.float32(1.0), "shift": jnp.float32(0.0)}
    agent = td3bc.make(CFG, venv, counted_reward, params)
    return env, agent, jax.jit(agent.step), jax.jit(agent.init)


@pytest.mark.slow
def test_td3bc_learns_pointmass_and_swaps_reward_params(setup):
    env, agent, step, init = setup
    evaluate = make_evaluator(env, agent.network)
    state = init(jax.random.key(0))
    before = float(evaluate(agent.policy(state), jax.random.key(1)))
    t0 = time.perf_counter()
    n = 480  # 61,440 env steps, 7,552 critic and 3,776 actor steps
    for _ in range(n):
        state, metrics = step(state)
    after = float(evaluate(agent.policy(state), jax.random.key(1)))
    print(f"TD3+BC pointmass: init {before:.1f}, trained {after:.1f} "
          f"({int(state.env_steps)} env steps, {time.perf_counter() - t0:.1f} s incl. compile)")
    # The bound of SAC's pointmass test: uniform random actions score about -130 (test_sac measures
    # it), reaching and holding the target above -25; the initial actor scores far below random.
    assert after > -30.0, (before, after)
    first = CFG.learning_starts // (CFG.train_freq * NUM_ENVS)  # the step that reaches learning_starts updates
    assert int(state.learner.grad_steps) == (n - first + 1) * CFG.grad_steps
    assert int(metrics["train/grad_steps"]) == int(state.learner.grad_steps)

    # Relabelling uses state.reward_params at every gradient step; new values do not retrace.
    traces = TRACES["reward_fn"]
    state = state.replace(reward_params={"scale": jnp.float32(0.0), "shift": jnp.float32(3.0)})
    state, metrics = step(state)
    np.testing.assert_allclose(metrics["train/reward"], 3.0, rtol=1e-6)
    assert TRACES["reward_fn"] == traces


def test_vmap_over_seeds_matches_separate_runs(setup):
    _, agent, step, init = setup
    keys = jax.random.split(jax.random.key(3), 3)
    n_steps = CFG.learning_starts // (CFG.train_freq * NUM_ENVS)  # through the first step with updates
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
        for a, b in zip(jax.tree_util.tree_leaves(pick(states.replay)), jax.tree_util.tree_leaves(state.replay)):
            np.testing.assert_allclose(a, b, rtol=1e-6, atol=1e-6)
        for name in ("train/critic_loss", "train/actor_loss", "train/q", "train/lambda", "train/episode_return"):
            np.testing.assert_allclose(vmetrics[name][i], metrics[name], rtol=1e-3, err_msg=name)
        # As in test_sac: Adam's first steps move a weight by up to ~lr even for a rounding-level gradient.
        for a, b in zip(jax.tree_util.tree_leaves(pick(states.learner)), jax.tree_util.tree_leaves(state.learner)):
            np.testing.assert_allclose(a, b, rtol=1e-3, atol=2 * CFG.actor_lr)


# --- bad input --------------------------------------------------------------------------------


def test_bad_config_and_input_fail_clearly(setup):
    _, agent, _, _ = setup
    for kwargs, message in [
        (dict(grad_steps=5, policy_delay=2), "grad_steps=5 must be a multiple of policy_delay=2"),
        (dict(alpha=0.0, bc_weight=0.0), "leave the actor no loss"),
        (dict(alpha=-1.0), "alpha must be >= 0 and finite, or None"),
        (dict(tau=0.0), "tau must be in"),
        (dict(hidden=(64, 0)), "hidden must hold at least one positive width"),
        (dict(batch_size=0), "batch_size must be a positive int"),
    ]:
        with pytest.raises(ValueError, match=message):
            td3bc.TD3BCConfig(**kwargs).validate()
    venv = TrainEnv(gj.make_env("pointmass"), num_envs=4)
    with pytest.raises(ValueError, match=r"shape \[N\] = \(256,\).*got \(256, 1\)"):
        td3bc.make(td3bc.TD3BCConfig(), venv, lambda p, obs, a, nobs: jnp.zeros((obs.shape[0], 1)), {})
    with pytest.raises(ValueError, match="buffer_size=100"):
        td3bc.make(td3bc.TD3BCConfig(buffer_size=100), venv)
    with pytest.raises(ValueError, match="reward_params"):
        td3bc.make(CFG, venv, None, {"scale": 1.0})
    state = jax.eval_shape(agent.init, jax.random.key(0))
    with pytest.raises(ValueError, match="obs/action widths 5/2, the env has 6/2"):
        agent.pretrain_bc(state, random_data(0, 5, 2), jax.random.key(0), 10)
    with pytest.raises(ValueError, match="steps must be a positive int"):
        agent.pretrain_bc(state, random_data(0, 6, 2), jax.random.key(0), 0)
    no_bc = td3bc.make_learning(td3bc.TD3BCConfig(bc_weight=0.0), 6, 2)
    with pytest.raises(ValueError, match="pretrain_bc needs TD3BCConfig.bc_weight > 0"):
        no_bc.pretrain(no_bc.init(jax.random.key(0)), random_data(0, 6, 2), None, jax.random.key(0), 1)


class _Rows:
    """A dataset stand-in for experiment.bc_policy: its rows as a Transition (and obs / action)."""

    def __init__(self, data: Transition):
        self.data, self.obs, self.action = data, np.asarray(data.obs), np.asarray(data.action)

    def transitions(self) -> Transition:
        return self.data


def test_maze_bc_baseline_is_td3bc_with_the_q_term_zeroed():
    # The paper's maze BC: TD3+BC's optimizer (the maze solver's config, alpha 2.5) with the Q
    # term zeroed, for bc.steps steps, through its deterministic actor and data normalisation.
    from guitar_jax.config import load_config
    from guitar_jax.experiment import bc_policy

    obs_size, act_size = 5, 2
    data = random_data(4, obs_size, act_size)
    steps = td3bc.BC_CHUNK + 100  # two compiled chunks
    cfg = load_config("bc", "antmaze_block", "paper", {"bc.steps": steps, "td3bc.hidden": [32, 32],
                                                       "td3bc.batch_size": 64, "td3bc.actor_lr": 1e-3})
    assert cfg.td3bc.alpha == 2.5 and cfg.bc.method == "td3bc"
    network, params, metrics = td3bc.behaviour_clone(cfg.td3bc, data, jax.random.key(0), steps)
    assert isinstance(network, DeterministicPolicyNetwork) and int(metrics["pretrain/steps"]) == steps
    # lambda = 0: the actor loss is the BC mse alone.
    assert float(metrics["pretrain/lambda"]) == 0.0
    np.testing.assert_allclose(metrics["pretrain/actor_loss"], metrics["pretrain/bc_mse"], rtol=1e-6)
    mse = float(jnp.mean(jnp.square(network.mode(params, data.obs) - data.action)))
    assert mse < 0.01, mse
    np.testing.assert_allclose(params.normalizer.mean, jnp.mean(data.obs, 0), rtol=1e-4, atol=1e-4)
    # experiment.bc_policy (--algo bc, bc_mix, the BC reference) takes this path on the mazes...
    maze_network, maze_params = bc_policy(cfg, [_Rows(data)], jax.random.key(0))
    assert maze_network == network
    for x, y in zip(jax.tree_util.tree_leaves(maze_params), jax.tree_util.tree_leaves(params)):
        np.testing.assert_array_equal(x, y)
    # ... and keeps the likelihood BC elsewhere.
    other = load_config("bc", "ant_long_legs", "paper", {"bc.steps": 10, "bc.hidden": [8]})
    assert type(bc_policy(other, [_Rows(data)], jax.random.key(0))[0]).__name__ == "PolicyNetwork"


def test_maze_bc_skips_the_critics_and_gives_the_actor_that_training_them_gives(monkeypatch):
    """behaviour_clone does not train the critics, which its actor (Q term zeroed) never reads: its
    actor equals that of the same pretraining steps with the critics trained beside it."""
    monkeypatch.setattr(td3bc, "BC_CHUNK", 40)
    cfg = td3bc.TD3BCConfig(hidden=(16,), batch_size=32, alpha=2.5)
    data, key, steps = random_data(6, 4, 2, n=64), jax.random.key(5), 80
    network, params, metrics = td3bc.behaviour_clone(cfg, data, key, steps)
    assert "pretrain/critic_loss" not in metrics and int(metrics["pretrain/steps"]) == steps
    learning = td3bc._bc_learning(cfg, data, steps)  # the same keys, chunks and steps, critics on
    k_init, k = jax.random.split(key)
    learner, with_critics = learning.init(k_init), None
    for size, kc in zip(td3bc._chunks(steps), jax.random.split(k, len(td3bc._chunks(steps)))):
        learner, with_critics = jax.jit(learning.pretrain, static_argnums=4)(learner, data, None, kc, size)
    assert float(with_critics["pretrain/critic_loss"]) > 0  # the critics did train there
    for x, y in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(learner.policy)):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)


def test_maze_bc_of_several_seeds_in_one_program_is_each_seed_alone(monkeypatch):
    """behaviour_clone_seeds (experiment.bc_policies on the mazes): seed s's actor and metrics are
    those of behaviour_clone with keys[s], within float32 rounding; two chunks of one size (one
    compile per call: behaviour_clone jits its own pretrain), so each with its own chunk key."""
    monkeypatch.setattr(td3bc, "BC_CHUNK", 15)
    cfg = td3bc.TD3BCConfig(hidden=(16,), batch_size=32, alpha=2.5)
    data, keys = random_data(5, 4, 2, n=64), jax.random.split(jax.random.key(3), 2)
    network, params, metrics = td3bc.behaviour_clone_seeds(cfg, data, keys, 30)
    np.testing.assert_array_equal(metrics["pretrain/steps"], [30, 30])
    for s in range(2):
        alone_network, alone, alone_metrics = td3bc.behaviour_clone(cfg, data, keys[s], 30)
        assert alone_network == network
        for x, y in zip(jax.tree_util.tree_leaves(params), jax.tree_util.tree_leaves(alone)):
            np.testing.assert_allclose(np.asarray(x)[s], y, rtol=1e-5, atol=1e-5)
        for name, value in alone_metrics.items():
            np.testing.assert_allclose(np.asarray(metrics[name])[s], value, rtol=1e-5, atol=1e-5, err_msg=name)
    leaf = np.asarray(jax.tree_util.tree_leaves(params.network)[-1])
    assert not np.allclose(leaf[0], leaf[1])  # the seeds differ


def test_actor_step_with_the_q_term_zeroed_is_the_bc_mse_by_hand_and_ignores_the_critics():
    # One pretraining step on a batch of the whole data (4 rows, drawn with replacement: the
    # loss is then the mse on the drawn rows, which must equal the mse on every draw we can
    # recompute): the loss is mean (pi(s) - a)^2 and other critics give the same actor.
    obs_size, act_size = 3, 1
    data = random_data(5, obs_size, act_size, n=4)
    learning = td3bc.make_learning(td3bc.TD3BCConfig(batch_size=4, hidden=(8,)), obs_size, act_size)  # alpha 2.5
    a = learning.init(jax.random.key(0))
    b = a.replace(q=learning.init(jax.random.key(7)).q)
    pretrain = jax.jit(learning.pretrain, static_argnums=4)
    out_a, m_a = pretrain(a, data, None, jax.random.key(1), 1)
    out_b, m_b = pretrain(b, data, None, jax.random.key(1), 1)
    idx = jax.random.randint(jax.random.split(jax.random.key(1))[0], (4,), 0, 4)  # pretrain's draw
    fitted = a.policy.replace(normalizer=out_a.policy.normalizer)  # the step normalises by the data first
    by_hand = jnp.mean(jnp.square(learning.network.mode(fitted, data.obs[idx]) - data.action[idx]))
    np.testing.assert_allclose(m_a["pretrain/actor_loss"], by_hand, rtol=1e-5)
    np.testing.assert_allclose(m_b["pretrain/actor_loss"], by_hand, rtol=1e-5)
    for x, y in zip(jax.tree_util.tree_leaves(out_a.policy.network), jax.tree_util.tree_leaves(out_b.policy.network)):
        np.testing.assert_array_equal(x, y)
    assert float(m_a["pretrain/critic_loss"]) != float(m_b["pretrain/critic_loss"])  # the critics did differ
