"""Variant specs: declarative TOML files under `envs/` (base model, MJCF edits, task, maze)."""

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from guitar_jax.paths import data_dir, env_names

TASK_KINDS = ("ant", "hopper", "humanoid", "maze", "reach")
_TOP_KEYS = {"description", "model", "base", "task", "physics", "maze", "edit"}
_TASK_KEYS = {"kind", "episode_length"}
_PHYSICS_KEYS = {"substeps", "iterations", "ls_iterations", "max_contact_points"}
_MAZE_KEYS = {"map", "scaling", "wall_height", "success", "goal_radius", "goal_line_x", "hallway_rows",
              "hallway_rewards", "score", "realizable_progress"}
MAZE_SUCCESS = ("goal_radius", "goal_line")
MAZE_SCORES = ("success", "progress")
_EDIT_TARGETS = {"joints": ("range",), "geoms": ("radius", "size"), "bodies": ("mass",)}


class SpecError(ValueError):
    """A variant spec file is malformed or names something its model lacks."""


@dataclasses.dataclass(frozen=True)
class Edit:
    """One MJCF edit: set `attribute` to `value` on every named element of `target` kind."""

    target: str  # "joints" | "geoms" | "bodies"
    names: tuple[str, ...]
    attribute: str
    value: Any
    source: str  # file that declared it, for error messages


@dataclasses.dataclass(frozen=True)
class MazeSpec:
    map: tuple[str, ...]
    scaling: float = 4.0
    wall_height: float = 2.0
    success: str = "goal_radius"  # "goal_radius" | "goal_line" (x >= goal_line_x, the paper's back-wall goal)
    goal_radius: float = 0.5
    goal_line_x: float = 0.0
    hallway_rows: tuple[int, ...] = ()
    hallway_rewards: tuple[float, ...] = ()
    score: str = "success"  # "success" (sparse reward on success) | "progress" (metres along the geodesic)
    realizable_progress: float = 0.0  # score "progress": metres of progress that count as success


@dataclasses.dataclass(frozen=True)
class VariantSpec:
    """A fully resolved variant: its own file plus everything inherited from `base` specs."""

    name: str
    description: str
    model: str  # "brax:<file>" (Brax's assets) or "pkg:<file>" (guitar_jax/envs/assets)
    task: str
    episode_length: int
    substeps: int
    iterations: int
    ls_iterations: int
    edits: tuple[Edit, ...]
    maze: MazeSpec | None
    base: str | None  # name of the spec this one extends
    root: str  # name of the spec at the bottom of the chain (no edits of its own)
    path: str
    max_contact_points: int | None = None  # MJX keeps this many deepest contacts per step (None: all)


def spec_names() -> list[str]:
    return env_names()


def _unknown_name_error(name: str) -> SpecError:
    return SpecError(f"unknown env '{name}'; valid names: {', '.join(spec_names())}")


def _read(name: str) -> tuple[dict, Path]:
    path = data_dir("envs") / f"{name}.toml"
    if not path.is_file():
        raise _unknown_name_error(name)
    try:
        raw = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from err
    _check_keys(path, "", raw, _TOP_KEYS)
    _check_keys(path, "task.", raw.get("task", {}), _TASK_KEYS)
    _check_keys(path, "physics.", raw.get("physics", {}), _PHYSICS_KEYS)
    _check_keys(path, "maze.", raw.get("maze", {}), _MAZE_KEYS)
    return raw, path


def _check_keys(path: Path, prefix: str, table: dict, allowed: set) -> None:
    extra = set(table) - allowed
    if extra:
        raise SpecError(f"{path}: unknown field(s) {sorted(prefix + k for k in extra)}; allowed: {sorted(allowed)}")


def _parse_edits(path: Path, raw_edits: list) -> list[Edit]:
    edits = []
    for i, entry in enumerate(raw_edits):
        targets = [t for t in _EDIT_TARGETS if t in entry]
        if len(targets) != 1:
            raise SpecError(f"{path}: edit[{i}] must name exactly one of {list(_EDIT_TARGETS)}, got {sorted(entry)}")
        target = targets[0]
        attrs = [k for k in entry if k != target]
        if len(attrs) != 1 or attrs[0] not in _EDIT_TARGETS[target]:
            raise SpecError(
                f"{path}: edit[{i}] on {target} sets {attrs}; it must set exactly one of {list(_EDIT_TARGETS[target])}"
            )
        names = entry[target]
        if isinstance(names, str):
            names = [names]
        edits.append(Edit(target, tuple(names), attrs[0], entry[attrs[0]], str(path)))
    return edits


def load_spec(name: str) -> VariantSpec:
    """Resolves `envs/<name>.toml` and its chain of bases into one `VariantSpec`."""
    chain = []
    seen = set()
    current = name
    while current is not None:
        if current in seen:
            raise SpecError(f"env '{name}': circular base chain {' -> '.join(seen)}")
        seen.add(current)
        raw, path = _read(current)
        chain.append((current, raw, path))
        current = raw.get("base")
    merged: dict[str, Any] = {"task": {}, "physics": {}, "maze": {}}
    edits: list[Edit] = []
    for _, raw, path in reversed(chain):  # root first, so children override
        for table in ("task", "physics", "maze"):
            merged[table].update(raw.get(table, {}))
        for key in ("model", "description"):
            if key in raw:
                merged[key] = raw[key]
        edits += _parse_edits(path, raw.get("edit", []))
    _, own, own_path = chain[0]
    root_name, root_raw, root_path = chain[-1]
    if "model" not in root_raw:
        raise SpecError(f"{root_path}: a spec without 'base' must give 'model'")
    task = merged["task"]
    if task.get("kind") not in TASK_KINDS:
        raise SpecError(f"{own_path}: task.kind must be one of {TASK_KINDS}, got {task.get('kind')!r}")
    episode_length = int(task.get("episode_length", 1000))
    if episode_length <= 0:
        raise SpecError(f"{own_path}: task.episode_length must be > 0, got {episode_length}")
    physics = merged["physics"]
    max_contacts = physics.get("max_contact_points")
    valid_limit = isinstance(max_contacts, int) and not isinstance(max_contacts, bool) and max_contacts > 0
    if max_contacts is not None and not valid_limit:
        raise SpecError(f"{own_path}: physics.max_contact_points must be an integer > 0 (or left out for all "
                        f"contacts), got {max_contacts!r}")
    maze = None
    if task["kind"] == "maze":
        m = merged["maze"]
        if "map" not in m:
            raise SpecError(f"{own_path}: a maze task needs maze.map")
        maze = MazeSpec(
            map=tuple(m["map"]),
            scaling=float(m.get("scaling", 4.0)),
            wall_height=float(m.get("wall_height", 2.0)),
            success=m.get("success", "goal_radius"),
            goal_radius=float(m.get("goal_radius", 0.5)),
            goal_line_x=float(m.get("goal_line_x", 0.0)),
            hallway_rows=tuple(m.get("hallway_rows", ())),
            hallway_rewards=tuple(float(r) for r in m.get("hallway_rewards", ())),
            score=m.get("score", "success"),
            realizable_progress=float(m.get("realizable_progress", 0.0)),
        )
        _check_maze(own_path, maze)
    return VariantSpec(
        name=name,
        description=merged.get("description", ""),
        model=merged["model"],
        task=task["kind"],
        episode_length=episode_length,
        substeps=int(physics.get("substeps", 5)),
        iterations=int(physics.get("iterations", 1)),
        ls_iterations=int(physics.get("ls_iterations", 4)),
        edits=tuple(edits),
        maze=maze,
        base=own.get("base"),
        root=root_name,
        path=str(own_path),
        max_contact_points=max_contacts,
    )


def _check_maze(path: Path, maze: MazeSpec) -> None:
    rows = maze.map
    if len({len(r) for r in rows}) != 1 or any(set(r) - set("01RG") for r in rows):
        raise SpecError(f"{path}: maze.map rows must be equal-length strings of 0, 1, R, G")
    text = "".join(rows)
    if text.count("R") != 1 or text.count("G") != 1:
        raise SpecError(f"{path}: maze.map must hold exactly one R (start) and one G (goal)")
    if maze.success not in MAZE_SUCCESS:
        raise SpecError(f"{path}: maze.success must be one of {MAZE_SUCCESS}, got {maze.success!r}")
    if maze.score not in MAZE_SCORES:
        raise SpecError(f"{path}: maze.score must be one of {MAZE_SCORES}, got {maze.score!r}")
    if maze.score == "progress" and not maze.realizable_progress > 0:
        raise SpecError(f"{path}: maze.score = 'progress' needs maze.realizable_progress > 0 (metres along the "
                        f"geodesic from the start that count as success), got {maze.realizable_progress}")
    if len(maze.hallway_rows) != len(maze.hallway_rewards):
        raise SpecError(f"{path}: maze.hallway_rows and maze.hallway_rewards must have the same length")
