"""ResetBuffer and TrainEnv: exact samples, horizon arithmetic, alpha mixing, model checks."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ModelMismatchError, ResetBuffer

ENV = "pointmass"  # H = 100
# TrainEnv's ways to auto-reset (its docstring); the tests of auto-resets run each.
MODES = {"chunks": dict(auto_reset="chunks"), "pool": dict(auto_reset="pool")}
AUTO_RESETS = pytest.mark.parametrize("mode", list(MODES))


@pytest.fixture(scope="module")
def env():
    return gj.make_env(ENV)


@pytest.fixture(scope="module")
def buffer(env):
    rng = np.random.default_rng(0)
    n = 7
    return ResetBuffer.create(env, rng.uniform(-1, 1, (n, 2)), rng.uniform(-1, 1, (n, 2)),
                              t=np.array([0, 10, 50, 90, 95, 97, 99]), goal=rng.uniform(-1, 1, (n, 2)))


@pytest.fixture(scope="module")
def sixteen(env, buffer):
    """Per mode: 16 envs reset into the buffer (alpha 1), the last 4 to start states only, with
    their jitted reset and step. Three tests share them, so each mode compiles once (the suite is
    compile-bound)."""
    @functools.cache
    def get(mode):
        venv = TrainEnv(env, num_envs=16, resets=buffer, alpha=1.0, learner_envs=4, **MODES[mode])
        return venv, jax.jit(venv.reset), jax.jit(venv.step)

    return get


@pytest.fixture(scope="module")
def one_step_episodes(env, buffer):
    """Per mode: 2,000 envs whose episodes last one step (alpha 0.5), with jitted reset, step and
    refresh, shared by the tests of fresh draws."""
    @functools.cache
    def get(mode):
        venv = TrainEnv(env, 2000, buffer, alpha=0.5, episode_length=1, **MODES[mode])
        return venv, jax.jit(venv.reset), jax.jit(venv.step), jax.jit(venv.refresh)

    return get


def test_buffer_resets_come_back_exactly(env, buffer):
    venv = TrainEnv(env, num_envs=64, resets=buffer, alpha=1.0)
    s = jax.jit(venv.reset)(jax.random.key(3))
    qpos, qvel = np.asarray(s.pipeline_state.qpos), np.asarray(s.pipeline_state.qvel)
    t, goal = np.asarray(s.info["t"]), np.asarray(s.info["goal"])
    for b in range(venv.num_envs):
        match = np.nonzero(np.all(np.asarray(buffer.qpos) == qpos[b], axis=1))[0]
        assert match.size == 1, "every reset state must be a buffer row, bit for bit"
        i = match[0]
        np.testing.assert_array_equal(qvel[b], np.asarray(buffer.qvel)[i])
        assert t[b] == int(buffer.t[i])
        np.testing.assert_array_equal(goal[b], np.asarray(buffer.goal)[i])
    assert len({tuple(q) for q in qpos}) > 3  # rows are drawn, not one repeated


@pytest.mark.slow
@AUTO_RESETS
def test_horizon_after_reset_to_t(env, sixteen, mode):
    """A reset to step t leaves H - t steps: the episode truncates exactly then, and restarts."""
    _, reset, step = sixteen(mode)
    s = reset(jax.random.key(1))
    H = env.episode_length
    t0 = np.asarray(s.info["t"])
    ended_at = np.full(16, -1)
    for k in range(1, 12):
        s = step(s, jnp.zeros((16, 2)))
        done = np.asarray(s.done) > 0
        ended_at[(ended_at < 0) & done] = k
        if k == 1:
            assert np.all(np.asarray(s.info["episode_length"]) == 1)
    late = t0 >= H - 11
    np.testing.assert_array_equal(ended_at[late], (H - t0)[late])
    assert np.all(ended_at[~late] == -1)
    assert step._cache_size() == 1


@pytest.mark.slow
def test_alpha_zero_resets_to_start_and_alpha_mixes(env, buffer, one_step_episodes):
    s0 = jax.jit(TrainEnv(env, 256, buffer, alpha=0.0).reset)(jax.random.key(0))
    assert np.all(np.asarray(s0.info["t"]) == 0)
    s5 = one_step_episodes("chunks")[1](jax.random.key(0))  # 2,000 envs, alpha 0.5
    in_buffer = (np.asarray(s5.pipeline_state.qpos)[:, None, :] == np.asarray(buffer.qpos)[None]).all(-1).any(-1)
    assert abs(in_buffer.mean() - 0.5) < 4 * np.sqrt(0.25 / 2000)


@pytest.mark.slow
@AUTO_RESETS
def test_auto_resets_draw_afresh_from_the_mix(buffer, one_step_episodes, mode):
    """Episodes of one step: every step resets all 2,000 envs, each to a fresh draw (a buffer row
    with probability alpha, t from the buffer; else a start state at t = 0), never the previous one
    (in the pool, when `refresh` runs between the steps)."""
    _, reset, step, refresh = one_step_episodes(mode)
    s = reset(jax.random.key(4))
    rows = np.asarray(buffer.qpos)
    before = np.asarray(s.pipeline_state.qpos)
    for _ in range(3):
        s = refresh(step(s, jnp.zeros((2000, 2))))
        assert np.all(np.asarray(s.done) == 1.0)
        qpos, t = np.asarray(s.pipeline_state.qpos), np.asarray(s.info["t"])
        match = (qpos[:, None, :] == rows[None]).all(-1)
        in_buffer = match.any(-1)
        assert abs(in_buffer.mean() - 0.5) < 4 * np.sqrt(0.25 / 2000)
        np.testing.assert_array_equal(t[in_buffer], np.asarray(buffer.t)[match[in_buffer].argmax(-1)])
        assert np.all(t[~in_buffer] == 0)
        starts = ~in_buffer & ~(before[:, None, :] == rows[None]).all(-1).any(-1)
        assert not np.any(np.all(qpos[starts] == before[starts], axis=1))  # start states are drawn again
        before = qpos
    assert step._cache_size() == 1


@pytest.mark.slow
def test_pool_repeats_its_pending_state_until_refreshed(one_step_episodes):
    """The pool: an env that ends twice before a refresh restarts from the same pending state (no
    conditional in step); `refresh` draws new ones for the envs that took theirs."""
    _, reset, step, refresh = one_step_episodes("pool")
    a = jnp.zeros((2000, 2))
    first = step(reset(jax.random.key(6)), a)
    second = step(first, a)
    np.testing.assert_array_equal(np.asarray(second.pipeline_state.qpos), np.asarray(first.pipeline_state.qpos))
    assert np.asarray(first.info["reset_pending_used"]).all()
    refreshed = refresh(first)
    assert not np.asarray(refreshed.info["reset_pending_used"]).any()
    third = step(refreshed, a)
    assert not np.all(np.asarray(third.pipeline_state.qpos) == np.asarray(first.pipeline_state.qpos), axis=1).all()


@pytest.mark.slow
@AUTO_RESETS
def test_transition_next_obs_is_pre_reset(sixteen, mode):
    venv, reset, step = sixteen(mode)
    s = reset(jax.random.key(2))
    for _ in range(12):
        prev = s
        a = jnp.ones((16, 2)) * 0.5
        s = step(prev, a)
        tr = venv.transition(prev, a, s)
        done = np.asarray(s.done) > 0
        # After an auto-reset, obs is the new episode's and next_obs the old one's last.
        np.testing.assert_array_equal(np.asarray(tr.next_obs)[~done], np.asarray(s.obs)[~done])
        np.testing.assert_array_equal(np.asarray(tr.discount), 1.0)  # pointmass never terminates
        if done.any():
            assert not np.allclose(np.asarray(tr.next_obs)[done], np.asarray(s.obs)[done])


@pytest.mark.slow
def test_fixed_horizon_ignores_terminations():
    """terminations=False (the IRL learner's fixed horizon, Config.learner_terminations=false):
    an ant reset above its healthy height (in the air) runs on, undiscounted, until the time
    limit; with terminations it ends at once with discount 0."""
    ant = gj.make_env("ant")
    H = ant.episode_length
    qpos = np.tile(np.asarray(ant.task.init_qpos, np.float32), (2, 1))
    qpos[:, 2] = 1.5  # torso above healthy_z[1] = 1.0: unhealthy for the two steps it falls
    buf = ResetBuffer.create(ant, qpos, np.zeros((2, ant.nv)), t=np.array([H - 2, H - 2]))
    ending, fixed = (TrainEnv(ant, 2, buf, alpha=1.0, terminations=flag) for flag in (True, False))

    @jax.jit
    def two_steps(key):
        out = []
        for venv in (ending, fixed):
            s0 = venv.reset(key)
            s1 = venv.step(s0, jnp.zeros((2, ant.action_size)))
            s2 = venv.step(s1, jnp.zeros((2, ant.action_size)))
            out.append((venv.transition(s0, None, s1), s1.done, venv.transition(s1, None, s2), s2.done))
        return out

    (tr1, done1, _, _), (fx1, fdone1, fx2, fdone2) = jax.device_get(two_steps(jax.random.key(0)))
    np.testing.assert_array_equal(done1, 1.0)
    np.testing.assert_array_equal(tr1.discount, 0.0)  # a true termination: no bootstrap
    np.testing.assert_array_equal(fdone1, 0.0)
    np.testing.assert_array_equal(fx1.discount, 1.0)
    np.testing.assert_array_equal(fdone2, 1.0)  # t reached H: the time limit ends it ...
    np.testing.assert_array_equal(fx2.truncation, 1.0)  # ... as a truncation
    np.testing.assert_array_equal(fx2.discount, 1.0)


def test_buffer_of_another_model_is_refused(env):
    ant = gj.make_env("ant")
    with pytest.raises(ModelMismatchError, match="nq 15, nv 14\\) does not match env 'pointmass' \\(model \\w+, nq 2, nv 2\\)"):
        ResetBuffer.create(env, np.zeros((3, 15)), np.zeros((3, 14)), recorded_on=("ant", ant.fingerprint))
    with pytest.raises(ModelMismatchError, match="fingerprint"):
        ResetBuffer.create(ant, np.zeros((3, 15)), np.zeros((3, 14)),
                           recorded_on=("ant_long_legs", gj.make_env("ant_long_legs").fingerprint))


def test_bad_wrapper_arguments(env, buffer):
    with pytest.raises(ValueError, match="alpha"):
        TrainEnv(env, 4, buffer, alpha=1.5)
    with pytest.raises(ValueError, match="needs a ResetBuffer"):
        TrainEnv(env, 4, None, alpha=0.5)
    with pytest.raises(ValueError, match="num_envs"):
        TrainEnv(env, 0)
    with pytest.raises(ValueError, match="auto_reset must be one of auto, chunks, pool, got 'lazy'"):
        TrainEnv(env, 4, auto_reset="lazy")


@pytest.mark.slow
def test_bc_rollin_buffer_on_a_goal_free_env():
    """from_rollin (the ant/humanoid finite-data settings' resets) on ant, whose goal is empty:
    [N, 0] goals once made its reshape divide by zero, so `python -m guitar_jax.run --env ant` failed."""
    from guitar_jax.policy import PolicyNetwork
    from guitar_jax.resets import from_rollin

    env = gj.make_env("ant")
    network = PolicyNetwork(env.observation_size, env.action_size, (32, 32))
    params = network.init(jax.random.key(0))
    # terminations=False: this untrained policy's sampled actions take the torso out of the healthy
    # range within tens of steps, and a roll-in that falls before its t resets to t = 0 (62 of 64
    # slots did), which test_rollin.py covers; here every slot hands over its own t.
    buf = from_rollin(env, network, params, num_states=64, key=jax.random.key(1), terminations=False)
    assert np.asarray(buf.qpos).shape == (64, env.sys.nq) and np.asarray(buf.qvel).shape == (64, env.sys.nv)
    assert np.asarray(buf.goal).shape == (64, 0)
    t = np.asarray(buf.t)
    assert t.min() >= 0 and t.max() < env.episode_length and len(np.unique(t)) > 10
    assert np.all(np.isfinite(np.asarray(buf.qpos)))
    venv = TrainEnv(env, num_envs=4, resets=buf, alpha=1.0)
    s = jax.jit(venv.reset)(jax.random.key(2))
    rows, qpos = np.asarray(buf.qpos), np.asarray(s.pipeline_state.qpos)
    for b in range(4):  # every reset is a buffer row (up to the reset's renormalised quaternion, ~1e-7)
        gap = np.abs(rows - qpos[b]).max(axis=1)
        assert gap.min() < 1e-6 and int(buf.t[gap.argmin()]) == int(s.info["t"][b]), (b, gap.min())


@pytest.mark.slow
@AUTO_RESETS
def test_learner_envs_never_reset_from_the_buffer(env, buffer, sixteen, mode):
    """The last `learner_envs` envs reset to the start distribution, at reset and at auto-reset
    (alpha = 1 sends every other env to the buffer)."""
    _, reset, step = sixteen(mode)
    s = reset(jax.random.key(5))
    in_buffer = lambda s: (np.asarray(s.pipeline_state.qpos)[:, None, :] == np.asarray(buffer.qpos)[None]).all(-1).any(-1)
    assert in_buffer(s)[:12].all() and not in_buffer(s)[12:].any()
    assert np.all(np.asarray(s.info["t"])[12:] == 0)
    for _ in range(env.episode_length + 1):  # the start-only envs truncate at H and restart
        s = step(s, jnp.zeros((16, 2)))
    np.testing.assert_array_equal(np.asarray(s.info["t"])[12:], 1)
    assert not in_buffer(s)[12:].any()
    with pytest.raises(ValueError, match=r"learner_envs must lie in \[0, num_envs=16\], got 17"):
        TrainEnv(env, 16, buffer, alpha=1.0, learner_envs=17)
