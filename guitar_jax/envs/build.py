"""Spec -> `mujoco.MjSpec` edits -> compiled `MjModel`, and the model fingerprints.

A model is a body (the robot: its bodies, joints, actuators and geoms, the floor included) in a
world (the maze's wall boxes, which `_add_maze` adds to the worldbody under WALL_PREFIX names).
`fingerprint` hashes both; `body_fingerprint` and `world_fingerprint` hash one each, so states of
one body can be checked for another world's walls instead of refused (resets.from_dataset_among_walls).
"""

import hashlib
import importlib.resources
from pathlib import Path

import mujoco
import numpy as np

from guitar_jax.envs.spec import MazeSpec, SpecError, VariantSpec

# Contact bits: feet touch the floor (bit 1); in mazes the torso and leg capsules touch walls (bit 2).
_FLOOR_BIT, _WALL_BIT = 1, 2
# Ant geoms that collide with maze walls: the torso and the leg/ankle capsules. The feet sit at
# the capsules' ends, so wall contacts through them would only add pairs (MJX cost) not physics.
# Name prefix of the maze's wall geoms: what separates a model's world from its body.
WALL_PREFIX = "wall_"
_ANT_WALL_GEOMS = ("torso_geom", "left_leg_geom", "right_leg_geom", "back_leg_geom", "rightback_leg_geom",
                   "left_ankle_geom", "right_ankle_geom", "third_ankle_geom", "fourth_ankle_geom")


def model_path(model: str) -> Path:
    """Resolves 'brax:<file>' (Brax's bundled assets) or 'pkg:<file>' (guitar_jax/envs/assets)."""
    source, _, filename = model.partition(":")
    if source == "brax":
        root = importlib.resources.files("brax") / "envs" / "assets"
    elif source == "pkg":
        root = importlib.resources.files("guitar_jax.envs") / "assets"
    else:
        raise SpecError(f"model '{model}' must start with 'brax:' or 'pkg:'")
    path = Path(str(root / filename))
    if not path.is_file():
        raise SpecError(f"model file {path} (from '{model}') does not exist")
    return path


def _apply_edit(spec: mujoco.MjSpec, edit) -> None:
    finder = {"joints": spec.joint, "geoms": spec.geom, "bodies": spec.body}[edit.target]
    for name in edit.names:
        element = finder(name)
        if element is None:
            raise SpecError(f"{edit.source}: {edit.target[:-1]} '{name}' (field '{edit.attribute}') "
                            f"does not exist in the base model")
        if edit.attribute == "range":
            element.range = np.asarray(edit.value, dtype=float)
        elif edit.attribute == "radius":
            size = np.array(element.size)
            size[0] = float(edit.value)
            element.size = size
        elif edit.attribute == "size":
            size = np.array(element.size)
            value = np.atleast_1d(np.asarray(edit.value, dtype=float))
            size[: value.size] = value
            element.size = size
        elif edit.attribute == "mass":
            element.mass = float(edit.value)


def cell_center(maze: MazeSpec, i: int, j: int) -> tuple[float, float]:
    """World (x, y) of cell (row i, col j); the start cell R sits at the origin (D4RL frame)."""
    ri, rj = _find(maze, "R")
    return (j - rj) * maze.scaling, (i - ri) * maze.scaling


def _find(maze: MazeSpec, char: str) -> tuple[int, int]:
    for i, row in enumerate(maze.map):
        if char in row:
            return i, row.index(char)
    raise SpecError(f"maze map has no '{char}'")


def wall_boxes(maze: MazeSpec) -> list[tuple[int, int, int, int]]:
    """Wall cells merged into rectangles (row0, col0, row1, col1), inclusive.

    Horizontal runs first, then runs with the same column span in consecutive rows merge
    vertically: the U-maze needs 5 boxes instead of 16, and MJX pays per geom pair.
    """
    runs = []
    for i, row in enumerate(maze.map):
        j = 0
        while j < len(row):
            if row[j] == "1":
                k = j
                while k + 1 < len(row) and row[k + 1] == "1":
                    k += 1
                runs.append([i, j, i, k])
                j = k + 1
            else:
                j += 1
    merged = []
    for run in runs:
        for box in merged:
            if box[2] == run[0] - 1 and box[1] == run[1] and box[3] == run[3]:
                box[2] = run[0]
                break
        else:
            merged.append(list(run))
    return [tuple(b) for b in merged]


def _add_maze(spec: mujoco.MjSpec, maze: MazeSpec) -> None:
    for name in _ANT_WALL_GEOMS:
        spec.geom(name).contype = _WALL_BIT
    for n, (i0, j0, i1, j1) in enumerate(wall_boxes(maze)):
        x0, y0 = cell_center(maze, i0, j0)
        x1, y1 = cell_center(maze, i1, j1)
        half = maze.scaling / 2
        spec.worldbody.add_geom(
            name=f"{WALL_PREFIX}{n}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            pos=[(x0 + x1) / 2, (y0 + y1) / 2, maze.wall_height / 2],
            size=[(x1 - x0) / 2 + half, (y1 - y0) / 2 + half, maze.wall_height / 2],
            contype=0,
            conaffinity=_WALL_BIT,
            rgba=[0.7, 0.5, 0.3, 1.0],
        )
    gx, gy = cell_center(maze, *_find(maze, "G"))
    spec.worldbody.add_site(name="goal", pos=[gx, gy, 0.1], size=[0.3, 0, 0], rgba=[1, 0, 0, 0.6])


def _limit_contacts(spec: mujoco.MjSpec, k: int) -> None:
    """MJX's `max_contact_points` custom numeric: each step keeps only the k deepest contacts.

    MJX solves for every contact a model could have, touching or not (the maze's leg capsules x
    wall boxes make 106 of them, Ant on open floor 4), so the limit cuts the solver's work where
    only a few touch at once. Native MuJoCo ignores it. MJX reads a numeric as numeric_data[id],
    which is its value only while every numeric before it holds one number; Brax's ant.xml starts
    with init_qpos (15), so the limit goes first and the model's own numerics follow unchanged.
    """
    own = [(n.name, list(n.data), n.size) for n in spec.numerics]
    for numeric in list(spec.numerics):
        spec.delete(numeric)
    first = spec.add_numeric(name="max_contact_points", data=[float(k)])
    first.size = 1
    for name, data, size in own:
        numeric = spec.add_numeric(name=name, data=data)
        numeric.size = size


def build_mjspec(spec: VariantSpec, with_edits: bool = True) -> mujoco.MjSpec:
    """The variant as an (uncompiled) MjSpec; `with_edits=False` gives its base model."""
    mj_spec = mujoco.MjSpec.from_file(str(model_path(spec.model)))
    opt = mj_spec.option
    # Brax's MJX settings: Newton with one iteration and four line-search steps, no Euler damping.
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = spec.iterations
    opt.ls_iterations = spec.ls_iterations
    opt.disableflags = opt.disableflags | mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    if with_edits:
        for edit in spec.edits:
            _apply_edit(mj_spec, edit)
        if spec.maze is not None:
            _add_maze(mj_spec, spec.maze)
        if spec.max_contact_points is not None:
            _limit_contacts(mj_spec, spec.max_contact_points)
    return mj_spec


def build_model(spec: VariantSpec, with_edits: bool = True) -> mujoco.MjModel:
    return build_mjspec(spec, with_edits).compile()


# Fields that define the kinematics, geometry, inertia and actuation of a model.
FINGERPRINT_FIELDS = (
    "body_parentid", "body_pos", "body_quat", "body_ipos", "body_iquat", "body_mass", "body_inertia",
    "jnt_type", "jnt_bodyid", "jnt_pos", "jnt_axis", "jnt_range", "jnt_limited",
    "dof_damping", "dof_armature",
    "geom_type", "geom_bodyid", "geom_size", "geom_pos", "geom_quat", "geom_contype", "geom_conaffinity",
    "geom_friction", "actuator_gear", "actuator_ctrlrange", "actuator_trnid",
)


def wall_geoms(model: mujoco.MjModel) -> np.ndarray:
    """Indices of the maze's wall geoms (the world); empty for a model without a maze."""
    return np.array([i for i in range(model.ngeom) if model.geom(i).name.startswith(WALL_PREFIX)], np.int64)


def _digest(counts, timestep, fields) -> str:
    """A short hash of integer counts, a timestep and (name, array) fields."""
    h = hashlib.sha256()
    h.update(np.array(counts, np.int64).tobytes())
    if timestep is not None:
        h.update(np.float32(timestep).tobytes())
    for field, value in fields:
        value = np.asarray(value)
        # Rounded float32 so that the same model compiled on another machine hashes the same.
        if value.dtype.kind == "f":
            value = np.round(value.astype(np.float64), 6).astype(np.float32)
        h.update(field.encode())
        h.update(np.ascontiguousarray(value).tobytes())
    return h.hexdigest()[:16]


def fingerprint(model: mujoco.MjModel) -> str:
    """A short hash of the compiled model's kinematic and geometric fields and timestep (body and world).

    Dataset cache keys and the recorded-on checks use it: its value must not change for a model.
    """
    return _digest([model.nq, model.nv, model.nu, model.nbody, model.ngeom], model.opt.timestep,
                   [(f, getattr(model, f)) for f in FINGERPRINT_FIELDS])


def body_fingerprint(model: mujoco.MjModel) -> str:
    """`fingerprint` of the model without its wall geoms: equal for the same robot among other walls."""
    rows = np.setdiff1d(np.arange(model.ngeom), wall_geoms(model))
    fields = [(f, np.asarray(getattr(model, f))[rows] if f.startswith("geom_") else getattr(model, f))
              for f in FINGERPRINT_FIELDS]
    return _digest([model.nq, model.nv, model.nu, model.nbody, rows.size], model.opt.timestep, fields)


def world_fingerprint(model: mujoco.MjModel) -> str:
    """A short hash of the wall geoms alone (the maze's layout); the same for every model without walls."""
    rows = wall_geoms(model)
    return _digest([rows.size], None, [(f, np.asarray(getattr(model, f))[rows])
                                       for f in FINGERPRINT_FIELDS if f.startswith("geom_")])


# Fields the compiler derives from geometry (inertiafromgeom), not edited directly.
DERIVED_FIELDS = frozenset({
    "actuator_acc0", "body_inertia", "body_invweight0", "body_ipos", "body_iquat", "body_mass",
    "body_subtreemass", "bvh_aabb", "cam_poscom0", "dof_M0", "dof_invweight0", "dof_length",
    "geom_aabb", "geom_rbound", "light_poscom0", "stat",
})


def model_diff(base: mujoco.MjModel, variant: mujoco.MjModel) -> dict[str, tuple]:
    """Every array field of MjModel that differs: {field: (base value, variant value)}."""
    out = {}
    for field in dir(variant):
        if field.startswith("_"):
            continue
        try:
            a, b = getattr(base, field), getattr(variant, field)
        except Exception:
            continue
        if isinstance(b, (int, np.integer)) and field.startswith("n") and a != b:
            out[field] = (a, b)
        if not isinstance(b, np.ndarray) or field.startswith("name") or field == "names":
            continue
        if a.shape != b.shape:
            out[field] = (a.shape, b.shape)
        elif not np.array_equal(a, b):
            out[field] = (a, b)
    return out
