"""How deep the robot's geoms sit in a model's maze walls, per state (native MuJoCo, on the host).

Used to move states recorded among one maze's walls into a model of the same body with other
walls (resets.from_dataset_among_walls): a state whose geoms sit deeper in the new walls than they
sat in the walls they were recorded among would start with the solver pushing the robot out of a
wall, a state no policy can reach there.
"""

import copy

import mujoco
import numpy as np

from guitar_jax.envs.build import wall_geoms

# A geom deeper than this (metres) in the new walls than in the old counts as inside them: the
# old walls' own contacts, which the recorded physics allowed, are never counted against a state.
INSIDE_TOLERANCE = 1e-3


def wall_depth(model: mujoco.MjModel, qpos: np.ndarray) -> np.ndarray:
    """[N] deepest penetration (metres, >= 0) of any geom into a wall geom of `model` at each qpos [N, nq].

    Only the geoms that collide with walls count (the ant's torso, leg and ankle capsules): a geom
    the walls ignore exerts no force where it overlaps one. 0 for a model without walls.
    """
    walls = wall_geoms(model)
    depth = np.zeros(len(qpos), np.float64)
    if walls.size == 0:
        return depth
    model = _wall_contacts_only(model, walls)
    data = mujoco.MjData(model)
    for n, q in enumerate(np.asarray(qpos, np.float64)):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_collision(model, data)
        if data.ncon:  # every contact left is one with a wall
            depth[n] = max(0.0, -float(data.contact.dist.min()))
    return depth


def _wall_contacts_only(model: mujoco.MjModel, walls: np.ndarray) -> mujoco.MjModel:
    """A copy of `model` whose only contact pairs are (wall, geom the walls collide with).

    No other geom keeps a contact affinity, and a geom keeps only the contact bits that walls
    answer: the floor's and the robot's own contacts are never generated (most states then touch
    nothing: 2.3x faster on 20,000 ant states, 50 us a state on a loaded 2-core host).
    """
    model = copy.deepcopy(model)
    others = np.setdiff1d(np.arange(model.ngeom), walls)
    wall_bits = np.bitwise_or.reduce(model.geom_conaffinity[walls])
    model.geom_contype[others] &= wall_bits
    model.geom_conaffinity[others] = 0
    model.geom_contype[walls] = 0
    return model


def inside_new_walls(recorded: mujoco.MjModel, target: mujoco.MjModel, qpos: np.ndarray,
                     tol: float = INSIDE_TOLERANCE) -> np.ndarray:
    """[N] bool: the state qpos [N, nq], recorded on `recorded`, sits inside a wall of `target`.

    Inside = a wall-colliding geom penetrates `target`'s walls more than `tol` deeper than it
    penetrated `recorded`'s: a state pressed against a wall both mazes share stays valid.
    """
    qpos = np.asarray(qpos)
    depth = wall_depth(target, qpos)
    inside = depth > tol
    # Only states deep in the new walls can be excused by the old: the second pass checks those alone.
    candidates = np.flatnonzero(inside)
    inside[candidates] = depth[candidates] > wall_depth(recorded, qpos[candidates]) + tol
    return inside
