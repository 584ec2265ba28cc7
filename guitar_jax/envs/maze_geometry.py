"""Maze geometry: BFS over the free cells of a maze map and the geodesic distance to its goal.

    d(p) = |p - target(cell(p))| + offset(cell(p))

BFS gives each free cell its number of moves D to the goal cell; a free cell other than the goal
aims at the centre of its next cell on a shortest path (offset = D_next * cell size), the goal
cell aims at the goal itself (offset 0), and a wall or unreachable cell (which the torso only
grazes at a wall's edge) aims at its nearest reachable free neighbour. So d(goal) = 0 and d(centre
of a cell D moves away) = D * cell size. Where the path turns, d drops by (1.5 - sqrt(1.25)) cells
(1.53 m in 4 m cells) at the boundary into the corner cell: it aims at the next centre from there.
Used by the expert shaping (experts/shaping.py) and the time maze's progress score (envs/tasks.py).
"""

from __future__ import annotations

import collections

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


WALL_RULES = ("closest", "farthest")


def distance_table(maze: MazeSpec, walls: str = "closest") -> tuple[np.ndarray, np.ndarray]:
    """Per cell the point to aim at, target [rows, cols, 2] (x, y in metres), and offset [rows, cols].

    walls: which reachable neighbour a wall cell aims at. "closest" (to the goal; the expert
    shaping's) or "farthest" (the maze scores'): a torso centre inside a wall cell is on top of
    the wall (the faces lie on the cell boundaries), and the ant can jump up there, so a score
    must not count that as a way round it.
    """
    if walls not in WALL_RULES:
        raise ValueError(f"walls must be one of {WALL_RULES}, got {walls!r}")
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
            else:  # wall / unreachable: the reachable neighbour closest to (or farthest from) the goal
                reach = [moves[i + di, j + dj] for di, dj in _MOVES if _free(maze, i + di, j + dj) and moves[i + di, j + dj] >= 0]
                best = (min if walls == "closest" else max)(reach) if reach else None
                want = lambda n, best=best: best is not None and moves[n] == best
            nxt = next(((i + di, j + dj) for di, dj in _MOVES
                        if _free(maze, i + di, j + dj) and moves[i + di, j + dj] >= 0 and want((i + di, j + dj))), None)
            if nxt is None:  # an isolated wall cell: aim at the goal from the far end of the maze
                target[i, j], offset[i, j] = cell_center(maze, *_find(maze, "G")), worst * s
            else:
                target[i, j], offset[i, j] = cell_center(maze, *nxt), moves[nxt] * s
    return target, offset


def cell_index(xy: jax.Array, scaling: float, start_cell: tuple[int, int], shape: tuple[int, int]
               ) -> tuple[jax.Array, jax.Array]:
    """(row, col) of the map cell holding each position xy [..., 2] (metres), clipped to the map."""
    rows, cols = shape
    i = jnp.clip(jnp.round(xy[..., 1] / scaling).astype(jnp.int32) + start_cell[0], 0, rows - 1)
    j = jnp.clip(jnp.round(xy[..., 0] / scaling).astype(jnp.int32) + start_cell[1], 0, cols - 1)
    return i, j


def geodesic(target, offset, scaling: float, start_cell: tuple[int, int], xy: jax.Array) -> jax.Array:
    """d(xy) in metres: xy [..., 2] -> [...], with the tables of `distance_table` ([rows, cols, 2], [rows, cols])."""
    target, offset = jnp.asarray(target), jnp.asarray(offset)
    i, j = cell_index(xy, scaling, start_cell, offset.shape)
    return jnp.linalg.norm(xy - target[i, j], axis=-1) + offset[i, j]
