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
goal through the free cells of the maze map:

    d(p) = |p - target(cell(p))| + offset(cell(p))

where BFS over free cells gives each cell its number of moves D to the goal cell; a free cell
other than the goal aims at the centre of its next cell on a shortest path (offset = D_next *
cell size), the goal cell aims at the goal itself (offset 0), and a wall or unreachable cell
(which the torso only grazes at a wall's edge) aims at its nearest reachable free neighbour. So
d(goal) = 0 and d(centre of a cell D moves away) = D * cell size. Observations of the maze task
are qpos [15] (x, y first), qvel [14], goal [2]; everything here reads (x, y) from obs[:, :2].

`path_starts` gives reset states spread over the cells of the start-goal path (exploring starts
for training only; evaluation always starts from the env's own start distribution).
"""

from __future__ import annotations

import collections
import dataclasses

import chex
import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.build import _find, cell_center
from guitar_jax.envs.spec import MazeSpec

_MOVES = ((-1, 0), (1, 0), (0, -1), (0, 1))  # BFS neighbour order: fixes ties between shortest paths


def _free(maze: MazeSpec, i: int, j: int) -> bool:
    return 0 <= i < len(maze.map) and 0 <= j < len(maze.map[0]) and maze.map[i][j] != "1"


def bfs_moves(maze: MazeSpec) -> np.ndarray:
    """Moves from every free cell to the goal cell, [rows, cols] int; -1 for walls and unreachable cells."""
    rows, cols = len(maze.map), len(maze.map[0])
    moves = np.full((rows, cols), -1, np.int64)
    goal = _find(maze, "G")
    moves[goal] = 0
    queue = collections.deque([goal])
    while queue:
        i, j = queue.popleft()
        for di, dj in _MOVES:
            n = (i + di, j + dj)
            if _free(maze, *n) and moves[n] < 0:
                moves[n] = moves[i, j] + 1
                queue.append(n)
    return moves


def shortest_path(maze: MazeSpec) -> list[tuple[int, int]]:
    """Cells (row, col) of one shortest path from the start cell R to the goal cell G, both included."""
    moves = bfs_moves(maze)
    cell = _find(maze, "R")
    if moves[cell] < 0:
        raise ValueError(f"maze {maze.map}: the goal cannot be reached from the start")
    path = [cell]
    while moves[cell] > 0:
        cell = next((cell[0] + di, cell[1] + dj) for di, dj in _MOVES
                    if _free(maze, cell[0] + di, cell[1] + dj) and moves[cell[0] + di, cell[1] + dj] == moves[cell] - 1)
        path.append(cell)
    return path


def distance_table(maze: MazeSpec) -> tuple[np.ndarray, np.ndarray]:
    """Per cell the point to aim at, target [rows, cols, 2] (x, y in metres), and offset [rows, cols]."""
    moves = bfs_moves(maze)
    rows, cols = moves.shape
    s = maze.scaling
    target = np.zeros((rows, cols, 2), np.float32)
    offset = np.zeros((rows, cols), np.float32)
    worst = int(moves.max()) + 1
    for i in range(rows):
        for j in range(cols):
            if moves[i, j] == 0:
                target[i, j], offset[i, j] = cell_center(maze, i, j), 0.0
                continue
            if moves[i, j] > 0:  # the neighbour one move closer
                want = lambda n: moves[n] == moves[i, j] - 1
            else:  # wall / unreachable: the reachable neighbour closest to the goal
                reach = [moves[i + di, j + dj] for di, dj in _MOVES if _free(maze, i + di, j + dj) and moves[i + di, j + dj] >= 0]
                best = min(reach) if reach else None
                want = lambda n, best=best: best is not None and moves[n] == best
            nxt = next(((i + di, j + dj) for di, dj in _MOVES
                        if _free(maze, i + di, j + dj) and moves[i + di, j + dj] >= 0 and want((i + di, j + dj))), None)
            if nxt is None:  # an isolated wall cell: aim at the goal from the far end of the maze
                target[i, j], offset[i, j] = cell_center(maze, *_find(maze, "G")), worst * s
            else:
                target[i, j], offset[i, j] = cell_center(maze, *nxt), moves[nxt] * s
    return target, offset


@dataclasses.dataclass(frozen=True)
class MazeShaping:
    """Static description of the shaped maze reward (everything that is not an array).

    Attributes:
      scaling: cell size in metres.
      start_cell: (row, col) of R, the origin of the world frame.
      success: "goal_radius" (within goal_radius of the goal) or "goal_cell" (inside the goal cell).
      goal_radius: metres.
      success_value: sparse reward on success; for the block mazes the hallway reward of the
        hallway that the shortest path runs through (the only way to the goal in either map).
      scale: Phi = -scale * d (per metre).
      gamma: discount of the shaping term (the solver's own discount keeps optimal policies).
    """

    scaling: float
    start_cell: tuple[int, int]
    success: str
    goal_radius: float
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
        goal_radius=float(maze.goal_radius), success_value=success_value(maze), scale=float(scale), gamma=float(gamma),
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
    rows, cols = params["offset"].shape
    i = jnp.clip(jnp.round(xy[..., 1] / info.scaling).astype(jnp.int32) + info.start_cell[0], 0, rows - 1)
    j = jnp.clip(jnp.round(xy[..., 0] / info.scaling).astype(jnp.int32) + info.start_cell[1], 0, cols - 1)
    return i, j


def geodesic_distance(info: MazeShaping, params: dict, xy: jax.Array) -> jax.Array:
    """Distance d (metres) to the goal through the maze: xy [N, 2] -> [N]."""
    chex.assert_rank(xy, 2)
    chex.assert_axis_dimension(xy, 1, 2)
    i, j = cell_index(info, params, xy)
    return jnp.linalg.norm(xy - params["target"][i, j], axis=-1) + params["offset"][i, j]


def is_success(info: MazeShaping, params: dict, xy: jax.Array) -> jax.Array:
    """The maze task's success test on torso positions xy [N, 2] -> [N] float (1.0 on success)."""
    delta = xy - params["goal"]
    if info.success == "goal_radius":
        ok = jnp.linalg.norm(delta, axis=-1) <= info.goal_radius
    else:
        ok = jnp.all(jnp.abs(delta) <= info.scaling / 2, axis=-1)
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
