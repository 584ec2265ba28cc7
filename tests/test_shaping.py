"""Maze-expert shaping (guitar_jax/experts/shaping.py) against distances counted by hand on the maps.

U-maze ('11111', '1R001', '11101', '1G001', '11111'), 4 m cells, origin at R's centre: the path
R(1,1) -> (1,2) -> (1,3) -> (2,3) -> (3,3) -> (3,2) -> G(3,1) is 6 moves, 24 m between centres.
Cell (i, j) has its centre at x = 4 (j - 1), y = 4 (i - 1).
"""

import jax.numpy as jnp
import numpy as np
import pytest

from guitar_jax.envs.spec import load_spec
from guitar_jax.experts.shaping import (bfs_moves, geodesic_distance, make_maze_shaping, path_starts, shortest_path,
                                        success_value)

UMAZE = load_spec("antmaze_umaze").maze


def centre(i, j):
    return [4.0 * (j - 1), 4.0 * (i - 1)]


def test_umaze_path_and_moves_match_the_map():
    assert shortest_path(UMAZE) == [(1, 1), (1, 2), (1, 3), (2, 3), (3, 3), (3, 2), (3, 1)]
    moves = bfs_moves(UMAZE)
    assert [moves[c] for c in shortest_path(UMAZE)] == [6, 5, 4, 3, 2, 1, 0]
    assert moves[0, 0] == -1 and moves[2, 1] == -1  # walls


def test_geodesic_distance_counts_cells_through_the_maze():
    _, params, info = make_maze_shaping(UMAZE, 1.0, 1.0)
    xy = jnp.asarray([centre(*c) for c in shortest_path(UMAZE)])
    np.testing.assert_allclose(geodesic_distance(info, params, xy), [24, 20, 16, 12, 8, 4, 0], atol=1e-5)
    # 1 m right of R's centre, on the way to (1,2): 23 m; the goal (0, 8) is 8 m from R as the crow
    # flies but 24 m through the maze.
    np.testing.assert_allclose(geodesic_distance(info, params, jnp.asarray([[1.0, 0.0]])), [23.0], atol=1e-5)


def test_progress_reward_is_scale_times_distance_gained():
    fn, params, _ = make_maze_shaping(UMAZE, 2.0, 1.0)
    obs = jnp.zeros((2, 31)).at[:, :2].set(jnp.asarray([[0.0, 0.0], [1.0, 0.0]]))
    nxt = jnp.zeros((2, 31)).at[:, :2].set(jnp.asarray([[1.0, 0.0], [0.0, 0.0]]))
    # 24 -> 23 m: +2 * 1; back 23 -> 24: -2 * 1; no success, so no sparse reward
    np.testing.assert_allclose(fn(params, obs, None, nxt), [2.0, -2.0], atol=1e-5)


def test_discounted_shaping_and_success_step_by_hand():
    fn, params, info = make_maze_shaping(UMAZE, 1.0, 0.99)
    obs = jnp.zeros((2, 31)).at[:, :2].set(jnp.asarray([[0.0, 0.0], [0.0, 8.6]]))
    nxt = jnp.zeros((2, 31)).at[:, :2].set(jnp.asarray([[1.0, 0.0], [0.0, 8.2]]))
    # row 0: 0.99 * (-23) - (-24) = 1.23; row 1 ends 0.2 m from the goal (success, Phi(terminal) = 0):
    # 1 + 0 - (-0.6) = 1.6
    assert info.success_value == 1.0
    np.testing.assert_allclose(fn(params, obs, None, nxt), [1.23, 1.6], atol=1e-5)


def test_block_mazes_success_value_is_the_hallway_the_path_takes():
    # learner's map: the way round is the bottom hallway (reward 0.9); the expert's: the top one (1.0)
    assert success_value(load_spec("antmaze_block").maze) == pytest.approx(0.9)
    assert success_value(load_spec("antmaze_block_expert").maze) == pytest.approx(1.0)


def test_path_starts_lie_in_path_cells_before_the_goal():
    class _Env:  # path_starts reads only these attributes
        spec = load_spec("antmaze_umaze")
        task = type("T", (), {"init_qpos": np.zeros(15, np.float32)})()
        nv = 14

    qpos, qvel = path_starts(_Env, 2000, seed=0, margin=1.2)
    assert qpos.shape == (2000, 15) and qvel.shape == (2000, 14) and not qvel.any()
    cells = {(int(round(y / 4)) + 1, int(round(x / 4)) + 1) for x, y in qpos[:, :2]}
    assert cells == set(shortest_path(UMAZE)[:-1])
    offsets = np.abs(qpos[:, :2] - 4.0 * np.round(qpos[:, :2] / 4.0))
    assert offsets.max() <= 2.0 - 1.2 + 1e-6


@pytest.mark.parametrize("scale, gamma, match", [(0.0, 1.0, "scale must be > 0"), (1.0, 1.5, "gamma must be in")])
def test_bad_shaping_arguments_are_refused(scale, gamma, match):
    with pytest.raises(ValueError, match=match):
        make_maze_shaping(UMAZE, scale, gamma)
