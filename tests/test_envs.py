"""Env layer: variant edits, MJX vs native MuJoCo, maze walls, compile-once, smoke per variant."""

import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.envs.build import DERIVED_FIELDS, build_model, model_diff, wall_boxes
from guitar_jax.envs.core import physics_ok
from guitar_jax.envs.spec import SpecError, load_spec

_JIT = {}


def jitted(name):
    """Session-wide jitted (reset, step) per env: each MJX compile costs 15-30 s on 2 cores."""
    if name not in _JIT:
        env = gj.make_env(name)
        _JIT[name] = (env, jax.jit(env.reset), jax.jit(env.step))
    return _JIT[name]


def _rad(deg):
    return np.deg2rad(np.asarray(deg, float))


# The paper's Tables 2 and 3 (ranges in degrees, sizes in metres).
PAPER_EDITS = {
    "ant_long_legs": {
        "jnt_range": {**{f"hip_{i}": _rad([-20, 40]) for i in range(1, 5)},
                      "ankle_1": _rad([40, 80]), "ankle_4": _rad([40, 80]),
                      "ankle_2": _rad([-60, -20]), "ankle_3": _rad([-60, -20])},
        "geom_radius": {g: 0.11 for g in [
            "aux_1_geom", "aux_2_geom", "aux_3_geom", "aux_4_geom", "left_leg_geom", "right_leg_geom",
            "back_leg_geom", "rightback_leg_geom", "left_ankle_geom", "right_ankle_geom",
            "third_ankle_geom", "fourth_ankle_geom"]},
    },
    "humanoid_long_thigh": {
        "jnt_range": {"right_hip_x": _rad([0, 30]), "left_hip_x": _rad([0, 30]), "left_knee": _rad([-100, 50])},
        "geom_radius": {"right_thigh1": 0.09, "right_foot": 0.1, "left_larm": 0.04},
    },
}


@pytest.mark.parametrize("name", sorted(PAPER_EDITS))
def test_variant_edits_match_paper_and_nothing_else_differs(name):
    spec = load_spec(name)
    base, variant = build_model(spec, with_edits=False), build_model(spec)
    edits = PAPER_EDITS[name]
    for joint, rng in edits["jnt_range"].items():
        np.testing.assert_allclose(variant.joint(joint).range, rng, atol=1e-9)
        assert not np.allclose(base.joint(joint).range, rng)
    for geom, radius in edits["geom_radius"].items():
        assert variant.geom(geom).size[0] == pytest.approx(radius)
        assert base.geom(geom).size[0] != pytest.approx(radius)
    diff = model_diff(base, variant)
    assert set(diff) - DERIVED_FIELDS == {"jnt_range", "geom_size"}
    # Only the edited rows changed.
    jnt_ids = {variant.joint(j).id for j in edits["jnt_range"]}
    geom_ids = {variant.geom(g).id for g in edits["geom_radius"]}
    assert set(np.nonzero(np.any(base.jnt_range != variant.jnt_range, axis=1))[0]) == jnt_ids
    changed = np.nonzero(np.any(base.geom_size != variant.geom_size, axis=1))[0]
    assert set(changed) == geom_ids
    # Every other size entry (capsule half-lengths) is untouched.
    np.testing.assert_array_equal(base.geom_size[:, 1:], variant.geom_size[:, 1:])


def test_every_registered_variant_builds_and_maze_maps():
    names = gj.list_envs()
    for required in ["ant", "ant_long_legs", "humanoid", "humanoid_long_thigh", "antmaze_umaze",
                     "antmaze_block_expert", "antmaze_block", "antmaze_time"]:
        assert required in names
    assert load_spec("antmaze_time").episode_length == 50
    assert load_spec("antmaze_block").maze.map[1] == "11001" and load_spec("antmaze_block").maze.map[3] == "10001"
    assert load_spec("antmaze_block_expert").maze.map[1] == "10001"
    # Merged wall boxes cover exactly the wall cells.
    for name in ["antmaze_umaze", "antmaze_block", "antmaze_block_expert"]:
        maze = load_spec(name).maze
        covered = {(i, j) for i0, j0, i1, j1 in wall_boxes(maze) for i in range(i0, i1 + 1) for j in range(j0, j1 + 1)}
        walls = {(i, j) for i, row in enumerate(maze.map) for j, c in enumerate(row) if c == "1"}
        assert covered == walls


def test_unknown_env_lists_valid_names():
    with pytest.raises(SpecError, match="valid names: .*ant_long_legs"):
        gj.make_env("ant_long_leg")


def test_spec_naming_missing_joint_names_file_and_field(tmp_path, monkeypatch):
    (tmp_path / "ant.toml").write_text(open(gj.envs.spec.data_dir("envs") / "ant.toml").read())
    (tmp_path / "bad.toml").write_text('base = "ant"\n[[edit]]\njoints = ["hip_9"]\nrange = [0.0, 1.0]\n')
    (tmp_path / "typo.toml").write_text('base = "ant"\n[task]\nepisode_lenght = 5\n')
    monkeypatch.setattr(gj.envs.spec, "data_dir", lambda kind: tmp_path)
    with pytest.raises(SpecError, match=r"bad\.toml: joint 'hip_9' \(field 'range'\) does not exist"):
        build_model(load_spec("bad"))
    with pytest.raises(SpecError, match=r"typo\.toml: unknown field\(s\) \['task.episode_lenght'\]"):
        load_spec("typo")
    (tmp_path / "few.toml").write_text('base = "ant"\n[physics]\nmax_contact_points = 0\n')
    with pytest.raises(SpecError, match=r"few\.toml: physics.max_contact_points must be an integer > 0.*got 0"):
        load_spec("few")


@pytest.mark.slow
@pytest.mark.parametrize("name,warmup", [("ant", 10), ("humanoid", 14), ("hopper", 15)])
def test_mjx_step_matches_native_mujoco(name, warmup):
    """Same state, same controls: MJX (float32) vs mujoco.mj_step (float64), Newton solver both.

    Measured differences are ~1e-7 in qpos and ~1e-5 in qvel after one env step (5 substeps);
    tolerances sit 100x above float32 round-off so that contact steps pass but a wrong substep
    count, control mapping or solver setting (errors of 1e-2 and up) fails.
    """
    env, reset, step = jitted(name)
    s = reset(jax.random.key(1))
    a = jax.random.uniform(jax.random.key(2), (env.action_size,), minval=-1, maxval=1)
    for _ in range(warmup):
        s = step(s, a)
    data = mujoco.MjData(env.mj_model)
    data.qpos[:] = np.asarray(s.pipeline_state.qpos, np.float64)
    data.qvel[:] = np.asarray(s.pipeline_state.qvel, np.float64)
    data.qacc_warmstart[:] = np.asarray(s.pipeline_state.qacc_warmstart, np.float64)
    lo, hi = env.mj_model.actuator_ctrlrange.T
    data.ctrl[:] = lo + (np.asarray(a, np.float64) + 1) * 0.5 * (hi - lo)
    s2 = step(s, a)
    contacts = 0
    for _ in range(env.n_substeps):
        mujoco.mj_step(env.mj_model, data)
        contacts = max(contacts, data.ncon)
    assert contacts > 0, "test state should have contacts"
    np.testing.assert_allclose(s2.pipeline_state.qpos, data.qpos, atol=1e-4)
    scale = max(1.0, float(np.abs(data.qvel).max()))
    np.testing.assert_allclose(s2.pipeline_state.qvel, data.qvel, atol=1e-3 * scale)


@pytest.mark.slow
def test_jitted_step_compiles_once_and_types_match():
    env, reset, step = jitted("ant")
    s0 = reset(jax.random.key(0))
    a = jnp.zeros(env.action_size)
    s1 = step(s0, a)
    step(s1, a)
    assert step._cache_size() == 1
    leaves0, leaves1 = jax.tree.leaves(s0), jax.tree.leaves(s1)
    assert jax.tree.structure(s0) == jax.tree.structure(s1)
    for x, y in zip(leaves0, leaves1):
        assert (x.shape, x.dtype, x.weak_type) == (y.shape, y.dtype, y.weak_type)


@pytest.mark.slow
def test_ant_driven_into_maze_wall_does_not_pass():
    """An ant thrown at +y 6 m/s (and up 2 m/s) towards the wall below its start cell stops at it.

    The wall cell below R spans y in [2, 6]. The same throw on the open floor (`ant`) carries
    the ant past y = 2.5, so this test fails if walls do not collide.
    """
    qvel = np.zeros(14, np.float32)
    qvel[1], qvel[2] = 6.0, 2.0  # a ballistic throw: friction would stop a sliding ant
    finals = {}
    for name in ["antmaze_umaze", "ant"]:
        env, reset, step = jitted(name)
        s = reset(jax.random.key(0))
        qpos = np.asarray(s.pipeline_state.qpos).copy()
        qpos[:3] = 0.0, 0.0, 0.8
        s = jax.jit(env.reset_to)(qpos, qvel, jnp.int32(0), jax.random.key(1), s.info["goal"])
        ys = []
        for _ in range(20):
            s = step(s, jnp.zeros(8))
            ys.append(float(s.pipeline_state.qpos[1]))
        finals[name] = max(ys)
    assert finals["ant"] > 2.5, finals
    assert finals["antmaze_umaze"] < 2.0 - 0.25 + 0.05, finals  # torso sphere radius 0.25


def test_maze_contact_limit_is_what_mjx_reads_and_keeps_brax_numerics():
    """MJX reads custom numerics by id (see build._limit_contacts): the limit must be the one it sees."""
    from mujoco import mjx
    from mujoco.mjx._src import collision_driver

    maze, ant = gj.make_env("antmaze_umaze"), gj.make_env("ant")
    assert load_spec("antmaze_block").max_contact_points == 24  # inherited from antmaze_umaze
    assert collision_driver._numeric(maze.mjx_model, "max_contact_points") == 24
    assert mjx.make_data(maze.mjx_model)._impl.contact.dist.shape == (24,)
    assert mjx.make_data(ant.mjx_model)._impl.contact.dist.shape == (4,)  # no limit: the 4 feet
    np.testing.assert_array_equal(maze.task.init_qpos, ant.task.init_qpos)  # Brax's init_qpos numeric kept


@pytest.mark.slow
def test_maze_contact_limit_leaves_the_accelerations_unchanged():
    """Ants pressed into the U-maze's walls: qacc with the 24-contact limit equals the unlimited model's."""
    import dataclasses

    from mujoco import mjx

    spec = load_spec("antmaze_umaze")
    models = [mjx.put_model(build_model(dataclasses.replace(spec, max_contact_points=k))) for k in (None, 24)]
    env = gj.make_env("antmaze_umaze")
    n = 64
    qpos, qvel, _ = jax.vmap(env.sample_start)(jax.random.split(jax.random.key(0), n))
    # Torso 0.15-0.65 m from the wall south of the start cell (y = 2), legs at random angles:
    # nearly every state touches the wall through its torso or legs (up to ~9 contacts at once).
    qpos = qpos.at[:, 1].set(jnp.linspace(1.35, 1.85, n))
    qpos = qpos.at[:, 7:].set(jax.random.uniform(jax.random.key(1), (n, 8), minval=-0.7, maxval=0.7))
    forward = jax.jit(jax.vmap(lambda m, q, v: mjx.forward(m, mjx.make_data(m).replace(qpos=q, qvel=v)),
                               in_axes=(None, 0, 0)))
    full, limited = (forward(m, qpos, qvel) for m in models)
    touching = np.asarray(full._impl.contact.dist) < 0
    wall_ids = [i for i in range(env.mj_model.ngeom) if env.mj_model.geom(i).name.startswith("wall_")]
    on_walls = (touching & np.isin(np.asarray(full._impl.contact.geom), wall_ids).any(-1)).sum(-1)
    assert touching.sum(-1).max() <= 24 and (on_walls >= 1).mean() > 0.9 and on_walls.max() >= 6, on_walls
    a, b = np.asarray(full.qacc), np.asarray(limited.qacc)
    np.testing.assert_allclose(b, a, rtol=1e-4, atol=1e-4 * (1.0 + np.abs(a).max()))


@pytest.mark.parametrize("name", ["pointmass"] + [pytest.param(n, marks=pytest.mark.slow) for n in (  # an MJX compile each
    "ant_long_legs", "humanoid_long_thigh", "hopper", "antmaze_block", "antmaze_block_expert", "antmaze_time")])
def test_smoke(name):
    """A jitted reset and step per variant: finite observation and reward, t = 1, and the step's
    state of the reset's structure and types. Where other tests here jit the variant's (reset,
    step) (hopper, antmaze_block), this one calls those (`jitted`): each compiles once; elsewhere
    one program of reset and step compiles faster than the two. The action is a float32 array, not
    weakly typed, as theirs: a weak-typed one would compile the step again."""
    if name in ("hopper", "antmaze_block"):
        env, reset, step = jitted(name)
        run = lambda k, a: step(reset(k), a)
    else:
        env = gj.make_env(name)
        run = jax.jit(lambda k, a: env.step(env.reset(k), a))
    s = run(jax.random.key(0), jnp.full(env.action_size, 0.3, jnp.float32))
    assert s.obs.shape == (env.observation_size,) and np.all(np.isfinite(np.asarray(s.obs)))
    assert np.isfinite(float(s.reward)) and s.info["t"] == 1
    r0 = jax.eval_shape(env.reset, jax.random.key(0))
    assert jax.tree.structure(r0) == jax.tree.structure(s)
    for x, y in zip(jax.tree.leaves(r0), jax.tree.leaves(s)):
        assert (x.shape, x.dtype, x.weak_type) == (y.shape, y.dtype, y.weak_type)


def test_a_step_whose_physics_blows_up_is_undone_and_ends_the_episode():
    """A NaN control (as a diverged policy sends) makes MJX's state NaN; the step keeps the last
    finite state, pays 0 and ends the episode, so no NaN reaches a replay buffer or a normaliser."""
    env = gj.make_env("pointmass")
    reset, step = jax.jit(env.reset), jax.jit(env.step)
    s0 = step(reset(jax.random.key(0)), jnp.full(env.action_size, 0.3, jnp.float32))
    bad = step(s0, jnp.full(env.action_size, jnp.nan, jnp.float32))
    assert float(bad.done) == 1.0 and float(bad.reward) == 0.0 and int(bad.info["t"]) == 2
    assert float(bad.metrics["physics_reset"]) == 1.0 and float(s0.metrics["physics_reset"]) == 0.0
    np.testing.assert_array_equal(np.asarray(bad.obs), np.asarray(s0.obs))
    np.testing.assert_array_equal(np.asarray(bad.pipeline_state.qvel), np.asarray(s0.pipeline_state.qvel))
    good = step(s0, jnp.full(env.action_size, -0.5, jnp.float32))
    assert float(good.done) == 0.0 and np.all(np.isfinite(np.asarray(good.obs)))
    assert not np.array_equal(np.asarray(good.obs), np.asarray(s0.obs))
    # Past native MuJoCo's bound (mjMAXVAL) counts as blown up too, though still finite.
    huge = s0.pipeline_state.replace(qvel=s0.pipeline_state.qvel.at[0].set(1e11))
    assert bool(physics_ok(s0.pipeline_state)) and not bool(physics_ok(huge))


class _Data:
    """A stand-in for mjx.Data where a task reads only qpos and qvel."""

    def __init__(self, qpos, qvel=None):
        self.qpos = jnp.asarray(qpos, jnp.float32)
        self.qvel = jnp.zeros_like(self.qpos) if qvel is None else jnp.asarray(qvel, jnp.float32)


def test_hopper_follows_gymnasium_v5_reward_termination_and_observation():
    """Hand-placed states: forward 0.016 m in dt 0.008 s is 2 m/s; |a|^2 = 0.75 costs 7.5e-4;
    the healthy bonus 1 is paid only while healthy (v5); each health bound ends the episode."""
    env = gj.make_env("hopper")
    task = env.task
    assert env.dt == pytest.approx(0.008) and task.z_offset == pytest.approx(1.25)
    assert (env.observation_size, env.action_size, env.episode_length) == (11, 3, 1000)
    action = jnp.full(3, 0.5)
    before = _Data([0.0, 0.0, 0.1, -0.3, -0.2, 0.1])

    def step_to(qpos, qvel=None):
        r, term, m, _ = task.reward(before, _Data(qpos, qvel), action, action, {}, env.dt)
        return float(r), float(term), m

    r, term, m = step_to([0.016, 0.0, 0.1, -0.3, -0.2, 0.1])
    assert r == pytest.approx(2.0 + 1.0 - 7.5e-4, abs=1e-5) and term == 0.0
    assert float(m["reward/forward"]) == pytest.approx(2.0, abs=1e-5) and float(m["reward/ctrl"]) == pytest.approx(-7.5e-4)
    for qpos, qvel in [([0.016, 0.0, 0.25, 0, 0, 0], None),     # torso angle 0.25 > 0.2
                       ([0.016, 0.0, -0.21, 0, 0, 0], None),    # angle < -0.2
                       ([0.016, -0.6, 0.0, 0, 0, 0], None),     # height 1.25 - 0.6 = 0.65 < 0.7
                       ([0.016, 0.0, 0.0, 0, 0, 0], [0, 0, 0, 150.0, 0, 0])]:  # |qvel| > 100
        r, term, m = step_to(qpos, qvel)
        assert term == 1.0 and r == pytest.approx(2.0 - 7.5e-4, abs=1e-5) and float(m["reward/healthy"]) == 0.0
    # Height above 0.7 counts, however high (healthy_z_range's upper end is inf).
    assert step_to([0.016, 5.0, 0.0, 0, 0, 0])[1] == 0.0
    # Observation: torso height, qpos[2:], qvel clipped to +-10.
    obs = task.observation(_Data([3.0, -0.1, 0.05, -0.3, -0.2, 0.1], [20.0, -1.0, 0.5, -30.0, 2.0, 0.0]), None)
    np.testing.assert_allclose(obs, [1.15, 0.05, -0.3, -0.2, 0.1, 10.0, -1.0, 0.5, -10.0, 2.0, 0.0], atol=1e-6)
    # Start: qpos and qvel within +-5e-3 of Brax's standing pose (all zeros, torso at 1.25 m).
    qpos, qvel, _ = jax.vmap(task.start)(jax.random.split(jax.random.key(0), 256))
    assert float(jnp.abs(qpos).max()) <= 5e-3 and float(jnp.abs(qvel).max()) <= 5e-3
    assert float(jnp.abs(qpos).max()) > 4e-3 and float(jnp.abs(qvel).max()) > 4e-3


def _maze_data(xy):
    """A maze torso at (x, y), the rest of qpos zero (only qpos[:2] enters the maze reward)."""
    return _Data(np.concatenate([np.asarray(xy, np.float32), np.zeros(13, np.float32)]))


def test_time_maze_scores_progress_along_the_maze_and_the_realizable_goal():
    """U-maze geodesic by hand (4 m cells, start cell centre 24 m from the goal; tests/test_shaping.py):
    progress (0, 0) -> (1, 0) is 1 m; the realizable goal is 2.5 m along; at (6.5, 0), in the corner
    cell, d aims at the next centre (8, 4): 12 + |(-1.5, -4)|; from (0, 1.5), d = 20 + |(-4, 1.5)|,
    onto the wall between the start and goal corridors, (0, 4), d aims back at the start cell: 24 + 4."""
    env = gj.make_env("antmaze_time")
    task, goal = env.task, jnp.asarray(env.task.goal_xy)
    assert (task.score, task.realizable_progress, task.start_distance) == ("progress", 2.5, 24.0)

    def step(a, b):
        r, term, m, _ = task.reward(_maze_data(a), _maze_data(b), None, None, {"goal": goal}, env.dt)
        return float(r), float(term), float(m["success"]), float(m["progress"])

    assert step((0.0, 0.0), (1.0, 0.0)) == pytest.approx((1.0, 0.0, 0.0, 1.0))
    assert step((1.0, 0.0), (0.0, 0.0)) == pytest.approx((-1.0, 0.0, 0.0, 0.0))
    assert step((2.0, 0.0), (2.6, 0.0)) == pytest.approx((0.6, 0.0, 1.0, 2.6), abs=1e-5)
    corner = 24.0 - (12.0 + math.hypot(1.5, 4.0))
    assert step((6.5, 0.0), (6.5, 0.0))[2:] == pytest.approx((1.0, corner), abs=1e-5)
    r, _, success, progress = step((0.0, 1.5), (0.0, 4.0))
    assert (success, progress) == (0.0, pytest.approx(-4.0)) and r == pytest.approx(20.0 + math.hypot(4.0, 1.5) - 28.0)
    # The far goal still ends the episode (it cannot be reached within T = 50 from the start).
    assert step((0.3, 8.0), (0.0, 8.0))[1] == 1.0
    # The U-maze itself keeps its sparse success reward.
    umaze = gj.make_env("antmaze_umaze").task
    r, term, m, _ = umaze.reward(_maze_data((0.0, 0.0)), _maze_data((0.2, 8.0)), None, None, {"goal": goal}, env.dt)
    assert (float(r), float(term), float(m["success"])) == (1.0, 1.0, 1.0)


def test_umaze_expert_scores_above_random_on_the_time_maze():
    """The shipped umaze expert, sampling its actions as the maze settings do, against uniform random
    actions, 32 episodes each of T = 50 from the start states (measured: expert 2.7-3.2 m and about
    half its episodes at the realizable goal; random 0.1 m)."""
    from guitar_jax.data import load_named_policy
    from guitar_jax.evaluate import make_joint_evaluator

    env = gj.make_env("antmaze_time")
    expert = load_named_policy("antmaze_umaze")
    evaluate = make_joint_evaluator(env, (expert.network, None), 32, deterministic=False)
    ev, rnd = jax.device_get(evaluate((expert.params, None), jax.random.split(jax.random.key(3), 2)))
    assert float(ev["eval/return"]) > 1.5 and abs(float(rnd["eval/return"])) < 0.75, (ev["eval/return"], rnd["eval/return"])
    assert float(ev["eval/success"]) >= 0.25 and float(rnd["eval/success"]) <= 0.1, (ev["eval/success"], rnd["eval/success"])
    assert float(ev["eval/episode_length"]) == 50.0


@pytest.mark.parametrize("hallway_y,expected", [(-4.0, 1.0), (4.0, 0.9)])
def test_block_maze_pays_by_the_hallway_crossed_to_the_goal_line(hallway_y, expected):
    """The learner's map: an ant placed in the top (y = -4) or bottom (y = +4) hallway, left of the
    goal line x = 4.0, scores nothing there; moved past the line it succeeds and ends the episode
    with 1.0 after the top hallway, 0.9 after the bottom one (info["hallway"] carries which)."""
    env, reset, step = jitted("antmaze_block")
    assert (env.task.success, env.task.goal_line_x) == ("goal_line", 4.0)
    s = reset(jax.random.key(0))
    qpos = np.asarray(s.pipeline_state.qpos).copy()
    qpos[:2] = 2.5, hallway_y
    s = jax.jit(env.reset_to)(qpos, np.zeros(env.nv, np.float32), jnp.int32(0), jax.random.key(1), s.info["goal"])
    assert int(s.info["hallway"]) == (0 if hallway_y < 0 else 1)
    s = step(s, jnp.zeros(8))
    assert (float(s.reward), float(s.done), float(s.metrics["success"])) == (0.0, 0.0, 0.0)
    qpos = np.asarray(s.pipeline_state.qpos).copy()
    qpos[:2] = 4.5, hallway_y
    s = step(s.replace(pipeline_state=s.pipeline_state.replace(qpos=jnp.asarray(qpos))), jnp.zeros(8))
    assert float(s.pipeline_state.qpos[0]) >= 4.0
    assert float(s.reward) == pytest.approx(expected) and float(s.done) == 1.0 and float(s.metrics["success"]) == 1.0


def test_block_maze_goal_line_by_hand():
    """The block mazes' task on hand-placed torsos: the line x >= 4 (not the goal cell) is success;
    the hallway seen last sets the reward; with none seen (a reset past the block) the lower one."""
    for name in ("antmaze_block", "antmaze_block_expert"):
        task = gj.make_env(name).task
        goal = jnp.asarray(task.goal_xy)
        assert task.goal_xy == pytest.approx((8.0, 0.0)) and task.hallway_rows == (1, 3)
        for via, expected in [((2.5, -4.0), 1.0), ((2.5, 4.0), 0.9)]:
            info = {"goal": goal, "hallway": jnp.int32(-1)}
            r, term, _, upd = task.reward(None, _maze_data(via), None, None, info, 0.05)
            assert (float(r), float(term)) == (0.0, 0.0)
            info = {**info, **upd}
            for past in [(4.0, via[1]), (7.0, 0.0)]:  # on the line in the hallway; in the goal column
                r, term, m, _ = task.reward(None, _maze_data(past), None, None, info, 0.05)
                assert (float(r), float(term), float(m["success"])) == (pytest.approx(expected), 1.0, 1.0)
        r, term, _, _ = task.reward(None, _maze_data((3.9, -4.0)), None, None, {"goal": goal, "hallway": jnp.int32(0)}, 0.05)
        assert (float(r), float(term)) == (0.0, 0.0)
        r, _, _, _ = task.reward(None, _maze_data((8.0, 0.0)), None, None, {"goal": goal, "hallway": jnp.int32(-1)}, 0.05)
        assert float(r) == pytest.approx(0.9)


def test_import_prints_nothing_when_warp_is_not_installed():
    # mujoco.mjx prints two "Failed to import warp" lines without its optional GPU backend;
    # `import guitar_jax` keeps stdout clean (a CLI's output and piped JSON stay readable).
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", "import guitar_jax, brax.envs"], capture_output=True, text=True,
                         check=True)
    assert "Failed to import" not in out.stdout, out.stdout
