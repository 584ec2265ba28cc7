"""Maze experts: potential-based shaping of the sparse success reward, and starts along the path.

The ground-truth maze reward is sparse (success ends the episode with reward 1.0, or 0.9 via the
bottom hallway of the block maze), which PPO does not find within a short budget. Shaping with a
potential (Ng, Harada and Russell 1999),

    r'(s, a, s') = r(s, a, s') + gamma * Phi(s') - Phi(s),    Phi(terminal) = 0,

leaves the optimal policies unchanged when its gamma is the solver's. That choice does not help
here, though: with the solver's gamma, Q'(s, a) = Q(s, a) - Phi(s), so the shaped advantages equal
the unshaped ones exactly (standing still at distance d earns (1 - gamma) * scale * d a step, which
cancels the approach bonus) and PPO learns from the discounted sparse reward alone
(0.99^300 = 0.05 for a goal 300 steps away). Measured on an H200 (2026-12-14, 20M env
steps, 4096 envs, gamma 0.99 in both): success 0.00 on all three maze recipes, the training return
falling from 0.45 to 0.15. So the recipes use gamma = 1 in the shaping term: the reward is then
scale * (d(s) - d(s')), progress along the geodesic, and the shaped return
scale * d(s_0) - (1 - gamma) * scale * sum_t gamma^t d(s_t+1) (the solver's gamma) prefers
policies that get close to the goal soonest, the same goal as the sparse reward's.
Here Phi(s) = -scale * d(s), with d the geodesic distance (metres) from the torso (x, y) to the
goal through the free cells of the maze map (guitar_jax/envs/maze_geometry.py). Observations of the maze task
are qpos [15] (x, y first), qvel [14], goal [2]; everything here reads (x, y) from obs[:, :2].

`path_starts` gives reset states spread over the cells of the start-goal path (exploring starts
for training only; evaluation always starts from the env's own start distribution).
"""

from __future__ import annotations

import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.envs import maze_geometry
from guitar_jax.envs.build import _find, cell_center
from guitar_jax.envs.maze_geometry import bfs_moves, distance_table, shortest_path  # noqa: F401 (re-exported)
from guitar_jax.envs.spec import MazeSpec

@dataclasses.dataclass(frozen=True)
class MazeShaping:
    """Static description of the shaped maze reward (everything that is not an array).

    Attributes:
      scaling: cell size in metres.
      start_cell: (row, col) of R, the origin of the world frame.
      success: "goal_radius" (within goal_radius of the goal) or "goal_line" (x >= goal_line_x).
      goal_radius: metres.
      goal_line_x: metres.
      success_value: sparse reward on success; for the block mazes the hallway reward of the
        hallway that the shortest path runs through (the only way to the goal in either map).
      scale: Phi = -scale * d (per metre).
      gamma: discount of the shaping term (the solver's own discount keeps optimal policies).
    """

    scaling: float
    start_cell: tuple[int, int]
    success: str
    goal_radius: float
    goal_line_x: float
    success_value: float
    scale: float
    gamma: float


def success_value(maze: MazeSpec) -> float:
    """The env's success reward along the shortest path: the reward of the last hallway row it passes."""
    if not maze.hallway_rows:
        return 1.0
    rows = [i for i, _ in shortest_path(maze)]
    passed = [k for i in rows for k, r in enumerate(maze.hallway_rows) if r == i]
    return float(maze.hallway_rewards[passed[-1]] if passed else min(maze.hallway_rewards))


def make_maze_shaping(maze: MazeSpec, scale: float, gamma: float):
    """(reward_fn, reward_params, MazeShaping) of the shaped ground-truth reward of a maze.

    reward_fn(params, obs [N,obs], action [N,act], next_obs [N,obs]) -> [N] follows the solvers'
    reward_fn convention; params holds the distance table (device arrays, so they are arguments
    of the jitted step, not constants).
    """
    if scale <= 0:
        raise ValueError(f"shaping scale must be > 0 (Phi = -scale * distance), got {scale}")
    if not 0.0 < gamma <= 1.0:
        raise ValueError(f"shaping gamma must be in (0, 1], got {gamma}")
    target, offset = distance_table(maze)
    info = MazeShaping(
        scaling=float(maze.scaling), start_cell=_find(maze, "R"), success=maze.success,
        goal_radius=float(maze.goal_radius), goal_line_x=float(maze.goal_line_x), success_value=success_value(maze),
        scale=float(scale), gamma=float(gamma),
    )
    params = {"target": jnp.asarray(target), "offset": jnp.asarray(offset),
              "goal": jnp.asarray(cell_center(maze, *_find(maze, "G")), jnp.float32)}

    def reward_fn(params, obs, action, next_obs):
        xy, xy_next = obs[:, :2], next_obs[:, :2]
        success = is_success(info, params, xy_next)
        phi = -info.scale * geodesic_distance(info, params, xy)
        phi_next = jnp.where(success, 0.0, -info.scale * geodesic_distance(info, params, xy_next))
        return success * info.success_value + info.gamma * phi_next - phi

    return reward_fn, params, info


def cell_index(info: MazeShaping, params: dict, xy: jax.Array) -> tuple[jax.Array, jax.Array]:
    """(row, col) of the map cell holding each position xy [..., 2] (metres), clipped to the map."""
    return maze_geometry.cell_index(xy, info.scaling, info.start_cell, params["offset"].shape)


def geodesic_distance(info: MazeShaping, params: dict, xy: jax.Array) -> jax.Array:
    """Distance d (metres) to the goal through the maze: xy [N, 2] -> [N]."""
    chex.assert_rank(xy, 2)
    chex.assert_axis_dimension(xy, 1, 2)
    return maze_geometry.geodesic(params["target"], params["offset"], info.scaling, info.start_cell, xy)


def is_success(info: MazeShaping, params: dict, xy: jax.Array) -> jax.Array:
    """The maze task's success test on torso positions xy [N, 2] -> [N] float (1.0 on success)."""
    if info.success == "goal_radius":
        ok = jnp.linalg.norm(xy - params["goal"], axis=-1) <= info.goal_radius
    else:
        ok = xy[..., 0] >= info.goal_line_x
    return ok.astype(jnp.float32)


def path_starts(env, n: int, seed: int, margin: float = 1.2) -> tuple[np.ndarray, np.ndarray]:
    """n start states (qpos [n, nq], qvel [n, nv]) at uniform points of the path cells before the goal.

    The ant keeps its standing pose (the env's init qpos, no velocity); its (x, y) is uniform in a
    square of half-width cell/2 - margin around a uniformly chosen cell centre of the shortest
    start-goal path (dead ends, where the block maze's hallway reward would differ, are left out).
    """
    maze = env.spec.maze
    half = maze.scaling / 2 - margin
    if half <= 0:
        raise ValueError(f"margin={margin} leaves no room in cells of {maze.scaling} m")
    cells = np.asarray([cell_center(maze, *c) for c in shortest_path(maze)[:-1]], np.float32)
    rng = np.random.default_rng(seed)
    xy = cells[rng.integers(0, len(cells), n)] + rng.uniform(-half, half, (n, 2)).astype(np.float32)
    qpos = np.tile(np.asarray(env.task.init_qpos, np.float32), (n, 1))
    qpos[:, :2] = xy
    return qpos, np.zeros((n, env.nv), np.float32)
