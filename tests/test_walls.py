"""Body and world of a model: states of one body move between mazes, losing those inside new walls.

The block setting (appendix E): the expert's map (antmaze_block_expert) opens the top hallway,
the learner's (antmaze_block) walls it off and opens the bottom one; same ant, other walls.
"""

import logging

import jax
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.config import ConfigError, load_config
from guitar_jax.data.format import Dataset, DatasetMeta
from guitar_jax.envs.build import body_fingerprint, build_model, fingerprint, world_fingerprint
from guitar_jax.envs.maze_geometry import cell_index
from guitar_jax.envs.spec import load_spec
from guitar_jax.experiment import build_resets
from guitar_jax.resets import ModelMismatchError, from_dataset_among_walls

EXPERT_MAZE, LEARNER_MAZE = "antmaze_block_expert", "antmaze_block"

# Torso (x, y) of hand-placed ant states (Brax's init pose) on the expert's map, with whether each
# sits inside a wall of the learner's map. Cells are 4 m, the start cell at the origin, row 1 is
# y = -4 (the top hallway, walled at column 1 in the learner's map), the ant's ankles reach 0.68 m
# in y from its torso, plus their 0.08 m radius.
HAND_PLACED = (
    ((0.0, -4.0), True),    # top hallway, column 1: a wall of the learner's map
    ((0.0, -1.5), True),    # start cell, torso free, but the ankles reach y = -2.26, into that wall
    ((0.0, 0.0), False),    # the start
    ((4.0, -4.0), False),   # top hallway, column 3: free in both maps
    ((4.0, -2.5), False),   # ankles in the block column (x 2..6, y -2..2), a wall of both maps: kept
    ((0.0, -1.0), False),   # ankles reach y = -1.76: clear of the new wall
)
HAND_DROPPED = sum(inside for _, inside in HAND_PLACED)


def _dataset_of(env, qpos, recorded_on=None) -> Dataset:
    """One-state episodes at qpos [N, nq] (zero velocity), recorded on `recorded_on` (default env)."""
    source = recorded_on or env
    n = len(qpos)
    meta = DatasetMeta(env=source.name, fingerprint=source.fingerprint, nq=env.nq, nv=env.nv,
                       obs_size=env.observation_size, action_size=env.action_size, goal_size=env.goal_size,
                       policy="hand", tremble=0.0, seed=0, n=n, extra={"setting": "hand_placed"})
    ones = np.ones(n, np.float32)
    return Dataset(obs=np.zeros((n, env.observation_size)), action=np.zeros((n, env.action_size)),
                   next_obs=np.zeros((n, env.observation_size)), qpos=qpos, qvel=np.zeros((n, env.nv)),
                   t=np.zeros(n), episode_id=np.arange(n), reward=np.zeros(n), done=ones, truncation=ones,
                   trembled=np.zeros(n, bool), meta=meta,
                   goal=np.zeros((n, env.goal_size)) if env.goal_size else None)


@pytest.fixture(scope="module")
def learner():
    return gj.make_env(LEARNER_MAZE)


@pytest.fixture(scope="module")
def hand_placed(learner):
    """The HAND_PLACED states as an expert dataset recorded on the expert's map."""
    expert_env = gj.make_env(EXPERT_MAZE)
    qpos = np.tile(expert_env.mj_model.qpos0, (len(HAND_PLACED), 1))
    qpos[:, :2] = [xy for xy, _ in HAND_PLACED]
    return _dataset_of(expert_env, qpos)


def _wall_cells(maze, xy):
    """[N] bool: the map cell under each xy [N, 2] is a wall of `maze`."""
    start = next((i, row.index("R")) for i, row in enumerate(maze.map) if "R" in row)
    i, j = cell_index(np.asarray(xy), maze.scaling, start, (len(maze.map), len(maze.map[0])))
    return np.array([maze.map[a][b] == "1" for a, b in zip(np.asarray(i), np.asarray(j))])


def _torso_in_walls(maze, qpos):
    """[N] bool: the torso centre lies inside a wall block of `maze` (its cell, below the wall's top).

    The expert climbs onto the block column now and then (torso at z 2.23 m and up on the 2 m
    walls): such a state is on a wall, not in it."""
    qpos = np.asarray(qpos)
    return _wall_cells(maze, qpos[:, :2]) & (qpos[:, 2] < maze.wall_height)


def test_block_mazes_share_the_body_not_the_world():
    models = {name: build_model(load_spec(name)) for name in (EXPERT_MAZE, LEARNER_MAZE, "ant", "ant_long_legs")}
    # The full fingerprints (dataset cache keys, the shipped policies' provenance) are unchanged.
    assert fingerprint(models[EXPERT_MAZE]) == "731ee9afbd50eed5"
    assert fingerprint(models[LEARNER_MAZE]) == "765c9e308f76cf57"
    assert body_fingerprint(models[EXPERT_MAZE]) == body_fingerprint(models[LEARNER_MAZE])
    assert world_fingerprint(models[EXPERT_MAZE]) != world_fingerprint(models[LEARNER_MAZE])
    # Another morphology is another body, in the same (empty) world.
    assert body_fingerprint(models["ant"]) != body_fingerprint(models["ant_long_legs"])
    assert world_fingerprint(models["ant"]) == world_fingerprint(models["ant_long_legs"])


def test_filter_resets_drop_the_states_inside_new_walls(learner, hand_placed, caplog):
    cfg = load_config("filter", LEARNER_MAZE, "cpu")
    with caplog.at_level(logging.INFO, logger="guitar_jax"):
        buffer = build_resets(cfg, learner, hand_placed, None, jax.random.key(0))
    assert HAND_DROPPED == 2
    assert buffer.dropped == HAND_DROPPED and buffer.size == len(HAND_PLACED) - HAND_DROPPED
    line = next(r.getMessage() for r in caplog.records if "reset distribution" in r.getMessage())
    assert f"{HAND_DROPPED} dropped: inside a wall of {LEARNER_MAZE}" in line, line
    kept = np.asarray(buffer.qpos)[:, :2]
    np.testing.assert_allclose(kept, [xy for xy, inside in HAND_PLACED if not inside])
    # The buffer names the learner's model (its states are valid there) and resets a TrainEnv.
    assert buffer.fingerprint == learner.fingerprint
    buffer.check(learner)


def test_kept_states_lie_outside_the_learner_walls(learner, hand_placed):
    buffer = from_dataset_among_walls(hand_placed, learner)
    torso = np.asarray(buffer.qpos)[:, :2]
    assert not _wall_cells(learner.spec.maze, torso).any() and not _torso_in_walls(learner.spec.maze, buffer.qpos).any()
    # The torso test alone keeps the state whose ankles are in the wall: the geoms decide.
    assert _wall_cells(learner.spec.maze, [xy for xy, _ in HAND_PLACED]).sum() == HAND_DROPPED - 1


def test_a_body_change_is_still_refused(learner):
    ant, long_legs = gj.make_env("ant"), gj.make_env("ant_long_legs")
    ds = _dataset_of(long_legs, np.tile(ant.mj_model.qpos0, (3, 1)), recorded_on=ant)
    cfg = load_config("filter", "ant_long_legs", "cpu")
    with pytest.raises(ConfigError, match="cannot be reset into another body"):
        build_resets(cfg, long_legs, ds, None, jax.random.key(0))
    with pytest.raises(ModelMismatchError, match="another body"):
        from_dataset_among_walls(ds, long_legs)


@pytest.mark.slow
def test_filter_reset_buffer_of_antmaze_block_builds():
    """The shipped expert's own states on its map (1,024 sampled-action transitions: 16 episodes of
    their first 64 steps, long enough to climb into the cell the learner's map walls off, as its
    100k-state setting collects them, whose collection takes ~15 min on 2 cores) reset into the
    learner's map. (64 episodes cost 50 s more on 2 cores and drop the same share, ~58%.)"""
    from guitar_jax.data import collect

    env = gj.make_env(LEARNER_MAZE)
    data = collect(gj.make_env(EXPERT_MAZE), EXPERT_MAZE, 1_024, num_envs=16, deterministic=False)
    resets = from_dataset_among_walls(data, env)
    maze = env.spec.maze
    # A lower bound by hand: torso centres inside the learner's walls where the expert's map is free.
    expert_maze = load_spec(EXPERT_MAZE).maze
    in_new_walls = _torso_in_walls(maze, data.qpos) & ~_torso_in_walls(expert_maze, data.qpos)
    assert resets.dropped >= int(in_new_walls.sum()) > 0
    assert resets.size + resets.dropped == len(data)
    assert not _torso_in_walls(maze, resets.qpos).any()
