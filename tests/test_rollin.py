"""BC roll-in resets (resets.Rollin): the pool matches the paper's fresh per-reset roll-ins and is
redrawn every outer iteration of the IRL loop.

The paper (appendix F): at each reset drawn with probability alpha, t ~ U{0..H-1}, the BC
policy rolls in from a start state for t steps (its stochastic actions), the learner takes over
with H - t steps left. The reference below computes exactly that, one independent roll-in per
reset, and the pool must agree with it within sampling error.
"""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

import guitar_jax as gj
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ResetBuffer, Rollin

ENV = "pointmass"  # H = 100, no termination
POOL = 2_000  # slots per statistics draw: 400 per t-bin, a mean shift of ~0.25 std shows
BINS = 5
P_MIN = 1e-3  # per test; the keys are fixed, so a pass or fail is reproducible


@pytest.fixture(scope="module")
def env():
    return gj.make_env(ENV)


@pytest.fixture(scope="module")
def bc(env):
    """A stochastic policy to roll in with: the shipped pointmass expert (any policy would do)."""
    policy = gj.data.load_named_policy("pointmass")
    return policy.network, policy.params


class ModeOf:
    """A policy whose `sample` is another network's mode: the old pool's policy, and what Rollin(actions="mode") must equal."""

    def __init__(self, network):
        self.network = network

    def sample(self, params, obs, key):
        return self.network.mode(params, obs), None


def fresh_rollins(env, network, params, key, n):
    """n independent resets as the paper draws them: t ~ U{0..H-1}, then t stochastic BC steps from
    a start state, each reset its own episode (qpos [n, nq], qvel [n, nv], t [n])."""
    k_t, k_run = jax.random.split(key)
    t = jax.random.randint(k_t, (n,), 0, env.episode_length)

    def one(t, key):
        k_start, k_act = jax.random.split(key)

        def body(i, state):
            action = network.sample(params, state.obs, jax.random.fold_in(k_act, i))[0]
            return env.step(state, action)

        state = jax.lax.fori_loop(0, t, body, env.reset(k_start))
        return state.pipeline_state.qpos, state.pipeline_state.qvel

    qpos, qvel = jax.jit(jax.vmap(one))(t, jax.random.split(k_run, n))
    return np.asarray(qpos), np.asarray(qvel), np.asarray(t)


def coords(qpos, qvel):
    return np.concatenate([np.asarray(qpos), np.asarray(qvel)], axis=1)  # pointmass: x, y, vx, vy


def mismatches(buffer: ResetBuffer, reference, horizon: int) -> list[str]:
    """Where the buffer's (t, state) differ from the reference's beyond sampling error: a
    chi-square test of t against U{0..H-1} on BINS bins, then per t-bin a two-sample KS test of
    each coordinate against the reference's states in the same bin."""
    ref_x, ref_t = coords(*reference[:2]), reference[2]
    x, t = coords(buffer.qpos, buffer.qvel), np.asarray(buffer.t)
    out = []
    edges = np.linspace(0, horizon, BINS + 1)
    counts = np.histogram(t, edges)[0]
    p_t = stats.chisquare(counts).pvalue
    if p_t < P_MIN:
        out.append(f"t not uniform: bin counts {counts.tolist()}, p={p_t:.2g}")
    for lo, hi in zip(edges[:-1], edges[1:]):
        mine, ref = x[(t >= lo) & (t < hi)], ref_x[(ref_t >= lo) & (ref_t < hi)]
        for c in range(x.shape[1]):
            p = stats.ks_2samp(mine[:, c], ref[:, c]).pvalue if len(mine) else 0.0
            if p < P_MIN:
                out.append(f"t in [{lo:.0f}, {hi:.0f}) coord {c}: mean {mine[:, c].mean() if len(mine) else np.nan:.3f} "
                           f"std {mine[:, c].std() if len(mine) else np.nan:.3f} vs fresh {ref[:, c].mean():.3f} "
                           f"{ref[:, c].std():.3f} (n {len(mine)}/{len(ref)}), KS p={p:.2g}")
    return out


@pytest.fixture(scope="module")
def reference(env, bc):
    return fresh_rollins(env, *bc, jax.random.key(100), 4_000)


@pytest.mark.slow
def test_pool_matches_fresh_per_reset_rollins(env, bc, reference):
    """A pool's t is uniform on [0, H) and its states per t-bin are distributed as fresh roll-ins."""
    buffer, fell = jax.jit(Rollin(env, *bc, POOL).draw)(jax.random.key(1))
    assert float(fell) == 0.0  # pointmass never terminates
    assert buffer.size == POOL and np.asarray(buffer.t).min() >= 0 and np.asarray(buffer.t).max() < env.episode_length
    assert mismatches(buffer, reference, env.episode_length) == []


@pytest.mark.slow
def test_the_check_rejects_deterministic_rollins(env, bc, reference):
    """The statistics check has power: the old pool's policy (BC's mode, no action noise) rolls in
    to other states, and the check names them (the same pool size, t still uniform)."""
    network, params = bc
    buffer, _ = jax.jit(Rollin(env, ModeOf(network), params, POOL).draw)(jax.random.key(1))  # as from_rollin did before
    found = mismatches(buffer, reference, env.episode_length)
    assert found and not any(f.startswith("t not uniform") for f in found), found


def old_fixed_pool(env, network, params, num_states, key, num_envs=64):
    """The pool before issue 42 (git dd10acf, resets.from_rollin): every visited (state, t) of
    num_envs deterministic BC episodes, num_states of them drawn once."""
    from guitar_jax.envs.rollout import rollout

    venv = TrainEnv(env, num_envs)
    _, rec = jax.jit(lambda k: rollout(
        venv.step, lambda s, _: (network.mode(params, s.obs), None),
        lambda s, a, aux, nxt: (s.pipeline_state.qpos, s.pipeline_state.qvel, s.info["t"]),
        venv.reset(k), None, length=env.episode_length, carry=venv.refresh))(key)
    qpos, qvel, t = (np.asarray(x).reshape((-1,) + x.shape[2:]) for x in rec)
    rows = np.random.default_rng(0).choice(qpos.shape[0], size=min(num_states, qpos.shape[0]), replace=False)
    return ResetBuffer.create(env, qpos[rows], qvel[rows], t=t[rows])


@pytest.mark.slow
def test_the_old_fixed_deterministic_pool_fails_the_check(env, bc, reference):
    network, params = bc
    found = mismatches(old_fixed_pool(env, network, params, POOL, jax.random.key(1)), reference, env.episode_length)
    assert found, "the old pool of 64 deterministic episodes passed the fresh roll-in check"


def test_a_fallen_rollin_resets_to_its_start_state(env):
    """A slot whose roll-in terminates at or before its t hands over its start state with t = 0.
    pointmass never terminates, so a policy that drives the env's done flag stands in: done after
    every step means every slot with t >= 1 fell."""

    class Still:
        def sample(self, params, obs, key):
            return jnp.zeros(obs.shape[:-1] + (env.action_size,)), None

    class Terminating:  # the env with its done flag raised after every step
        def __init__(self, env):
            self._env = env

        def __getattr__(self, name):
            return getattr(self._env, name)

        def step(self, state, action):
            return self._env.step(state, action).replace(done=jnp.ones(()))

    buffer, fell = jax.jit(Rollin(Terminating(env), Still(), None, 64).draw)(jax.random.key(3))
    t_drawn = jax.random.randint(jax.random.split(jax.random.key(3), 3)[0], (64,), 0, env.episode_length)
    starts = jax.vmap(env.reset)(jax.random.split(jax.random.split(jax.random.key(3), 3)[1], 64))
    assert np.all(np.asarray(buffer.t) == 0)
    np.testing.assert_allclose(np.asarray(buffer.qpos), np.asarray(starts.pipeline_state.qpos), atol=1e-6)
    assert float(fell) == pytest.approx(float(np.mean(np.asarray(t_drawn) >= 1)))
    kept, _ = jax.jit(Rollin(Terminating(env), Still(), None, 64, terminations=False).draw)(jax.random.key(3))
    np.testing.assert_array_equal(np.asarray(kept.t), np.asarray(t_drawn))  # terminations off: no falls


def test_with_resets_resets_into_the_new_buffer(env):
    """TrainEnv.with_resets: the same env resetting from another buffer of the same shapes."""
    rng = np.random.default_rng(0)
    make = lambda: ResetBuffer.create(env, rng.uniform(-1, 1, (5, 2)), rng.uniform(-1, 1, (5, 2)),
                                      t=rng.integers(0, 100, 5), goal=rng.uniform(-1, 1, (5, 2)))
    old, new = make(), make()
    venv = TrainEnv(env, 8, old, alpha=1.0, auto_reset="chunks")
    s = jax.jit(venv.with_resets(new).reset)(jax.random.key(0))
    rows = np.asarray(new.qpos)
    for b in range(8):
        assert np.abs(rows - np.asarray(s.pipeline_state.qpos[b])).max(axis=1).min() < 1e-6
    with pytest.raises(ValueError, match="same size"):
        venv.with_resets(ResetBuffer.create(env, np.zeros((3, 2)), np.zeros((3, 2))))
    with pytest.raises(ValueError, match="build the TrainEnv with one"):
        TrainEnv(env, 8).with_resets(new)


@pytest.mark.slow
def test_the_irl_loop_redraws_the_pool_every_iteration(env, bc):
    """reset_mode bc_rollin in the loop: every outer iteration resets into a pool drawn from its state's
    key (a new pool after a step, the same pool for the same state), and reports the fallen fraction."""
    from guitar_jax.config import load_config
    from guitar_jax.data import get_dataset

    cfg = load_config("guitar", ENV, "cpu", {"num_envs": 16, "disc_every": 1_600, "total_env_steps": 3_200,
                                            "disc.batch_size": 256, "rollin_states": 32, "alpha": 1.0})
    algo = gj.irl.make(cfg, env, get_dataset("pointmass_expert"), Rollin(env, *bc, 32))
    pool = jax.jit(algo.reset_pool)
    state = algo.init(jax.random.key(0))
    first, again = pool(state)[0], pool(state)[0]
    state, metrics = jax.jit(algo.step)(state)
    second = pool(state)[0]
    np.testing.assert_array_equal(np.asarray(first.qpos), np.asarray(again.qpos))  # a function of the key
    assert not np.allclose(np.asarray(first.qpos), np.asarray(second.qpos))  # redrawn after a step
    assert not np.array_equal(np.asarray(first.t), np.asarray(second.t))
    assert float(metrics["resets/rollin_fell"]) == 0.0
    assert np.isfinite(float(metrics["disc/loss"]))


def test_mode_actions_roll_in_by_the_policys_mode(env, bc):
    """rollin_actions = "mode": the pool rolled in by network.mode (bit for bit), not its samples."""
    network, params = bc
    mode, _ = jax.jit(Rollin(env, network, params, 64, actions="mode").draw)(jax.random.key(1))
    by_hand, _ = jax.jit(Rollin(env, ModeOf(network), params, 64).draw)(jax.random.key(1))
    sampled, _ = jax.jit(Rollin(env, network, params, 64).draw)(jax.random.key(1))
    np.testing.assert_array_equal(np.asarray(mode.qpos), np.asarray(by_hand.qpos))
    np.testing.assert_array_equal(np.asarray(mode.t), np.asarray(sampled.t))  # the same t, other actions
    assert not np.allclose(np.asarray(mode.qpos), np.asarray(sampled.qpos))
    with pytest.raises(ValueError, match="rollin_actions"):
        Rollin(env, network, params, 64, actions="argmax")


def test_a_sweep_members_flag_picks_its_actions(env, bc):
    """In a sweep the action rule is a member's data, a bool (True: mode): vmapped over members
    [mode, sample], each member's pool is that of Rollin(actions="mode") and of "sample" alone."""
    network, params = bc
    key = jax.random.key(1)
    draw = lambda mode: dataclasses.replace(Rollin(env, network, params, 64), actions=mode).draw(key)[0]
    pools = jax.jit(jax.vmap(draw))(jnp.asarray([True, False]))
    for member, actions in enumerate(("mode", "sample")):
        alone, _ = jax.jit(Rollin(env, network, params, 64, actions=actions).draw)(key)
        np.testing.assert_array_equal(np.asarray(pools.t[member]), np.asarray(alone.t))
        np.testing.assert_allclose(np.asarray(pools.qpos[member]), np.asarray(alone.qpos), rtol=1e-5, atol=1e-5)
    assert not np.allclose(np.asarray(pools.qpos[0]), np.asarray(pools.qpos[1]))


def test_the_config_picks_the_rollin_actions(env):
    from guitar_jax.config import ConfigError, load_config
    from guitar_jax.data import get_dataset
    from guitar_jax.experiment import build_resets

    sets = {"reset_mode": "bc_rollin", "rollin_actions": "mode", "bc.steps": 20, "bc.log_every": 10}
    cfg = load_config("filter", ENV, "cpu", sets)
    rollin = build_resets(cfg, env, get_dataset("pointmass_expert"), None, jax.random.key(0))
    assert isinstance(rollin, Rollin) and rollin.actions == "mode"
    with pytest.raises(ConfigError, match="rollin_actions.*sample"):
        load_config("filter", ENV, "cpu", {**sets, "rollin_actions": "greedy"})
