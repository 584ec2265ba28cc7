"""Tasks: start distribution, observation, ground-truth reward and termination per env kind.

Every function is pure and unbatched; `MjxEnv` calls them around the physics.

Locomotion follows Brax's `ant` / `humanoid` (mjx backend) rewards and terminations; the
humanoid observation is gymnasium's Humanoid-v5 without contact forces (qpos[2:], qvel,
cinert[1:], cvel[1:], qfrc_actuator[6:]). The hopper is Brax's model with gymnasium Hopper-v5's
observation, reward and termination. As in gymnasium and Brax, derived quantities after a
step (cinert, cvel, xipos) are those MuJoCo computed at the start of the last substep.
"""

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from guitar_jax.envs import maze_geometry
from guitar_jax.envs.build import _find, cell_center
from guitar_jax.envs.spec import VariantSpec

F32 = jnp.float32


def _zero() -> jax.Array:
    return jnp.zeros((), F32)


@dataclasses.dataclass(frozen=True)
class Task:
    """Base: subclasses fill in the pieces of one task kind. Shapes are per env (unbatched)."""

    init_qpos: np.ndarray
    goal_size: int = 0
    metric_names: tuple[str, ...] = ()

    def start(self, key: jax.Array) -> tuple[jax.Array, jax.Array, jax.Array]:
        """A start-distribution sample: qpos [nq], qvel [nv], goal [goal]."""
        raise NotImplementedError

    def default_goal(self, key: jax.Array) -> jax.Array:
        return jnp.zeros((self.goal_size,), F32)

    def observation(self, data, goal: jax.Array) -> jax.Array:
        raise NotImplementedError

    def init_info(self, data, goal: jax.Array) -> dict:
        return {}

    def reward(self, data0, data, ctrl: jax.Array, action: jax.Array, info: dict, dt: float):
        """(reward [], terminated [] in {0, 1}, metrics {name: []}, info updates)."""
        raise NotImplementedError

    def zero_metrics(self) -> dict:
        return {name: _zero() for name in self.metric_names}


@dataclasses.dataclass(frozen=True)
class AntRun(Task):
    """Brax Ant: forward velocity + 1 healthy - 0.5 |a|^2; terminates when torso z leaves (0.2, 1)."""

    healthy_z: tuple[float, float] = (0.2, 1.0)
    reset_noise: float = 0.1
    metric_names: tuple[str, ...] = ("reward/forward", "reward/healthy", "reward/ctrl", "x_position", "x_velocity")

    def start(self, key):
        k1, k2 = jax.random.split(key)
        nq, nv = self.init_qpos.shape[0], self.init_qpos.shape[0] - 1
        qpos = jnp.asarray(self.init_qpos, F32) + jax.random.uniform(
            k1, (nq,), F32, -self.reset_noise, self.reset_noise)
        qvel = self.reset_noise * jax.random.normal(k2, (nv,), F32)
        return qpos, qvel, self.default_goal(key)

    def observation(self, data, goal):
        return jnp.concatenate([data.qpos[2:], data.qvel]).astype(F32)

    def reward(self, data0, data, ctrl, action, info, dt):
        # The free joint sits at the torso origin, so qpos[:3] is the torso position.
        velocity = (data.qpos[0] - data0.qpos[0]) / dt
        ctrl_cost = 0.5 * jnp.sum(jnp.square(action))
        z = data.qpos[2]
        healthy = (z > self.healthy_z[0]) & (z < self.healthy_z[1])
        reward = velocity + 1.0 - ctrl_cost
        metrics = {"reward/forward": velocity, "reward/healthy": jnp.ones((), F32), "reward/ctrl": -ctrl_cost,
                   "x_position": data.qpos[0], "x_velocity": velocity}
        return reward.astype(F32), 1.0 - healthy.astype(F32), metrics, {}


def noisy_start(key: jax.Array, init_qpos, nv: int, noise: float) -> tuple[jax.Array, jax.Array]:
    """init_qpos [nq] and zero velocities [nv], each entry plus U(-noise, noise) (gymnasium's reset)."""
    k1, k2 = jax.random.split(key)
    qpos = jnp.asarray(init_qpos, F32) + jax.random.uniform(k1, (init_qpos.shape[0],), F32, -noise, noise)
    return qpos, jax.random.uniform(k2, (nv,), F32, -noise, noise)


@dataclasses.dataclass(frozen=True)
class HumanoidRun(Task):
    """Brax Humanoid: 1.25 com x-velocity + 5 healthy - 0.1 |ctrl|^2; terminates when z leaves (1, 2)."""

    body_mass: np.ndarray = None
    healthy_z: tuple[float, float] = (1.0, 2.0)
    reset_noise: float = 1e-2
    metric_names: tuple[str, ...] = ("reward/forward", "reward/healthy", "reward/ctrl", "x_position", "x_velocity")

    def start(self, key):
        qpos, qvel = noisy_start(key, self.init_qpos, self.init_qpos.shape[0] - 1, self.reset_noise)
        return qpos, qvel, self.default_goal(key)

    def observation(self, data, goal):
        impl = getattr(data, "_impl", data)  # mjx 3.17 keeps cinert on the JAX impl
        return jnp.concatenate([
            data.qpos[2:], data.qvel, impl.cinert[1:].ravel(), data.cvel[1:].ravel(), data.qfrc_actuator[6:],
        ]).astype(F32)

    def _com(self, data):
        mass = jnp.asarray(self.body_mass, F32)
        return jnp.sum(mass[:, None] * data.xipos, axis=0) / jnp.sum(mass)

    def reward(self, data0, data, ctrl, action, info, dt):
        velocity = (self._com(data)[0] - self._com(data0)[0]) / dt
        forward = 1.25 * velocity
        ctrl_cost = 0.1 * jnp.sum(jnp.square(ctrl))
        z = data.qpos[2]
        healthy = (z > self.healthy_z[0]) & (z < self.healthy_z[1])
        reward = forward + 5.0 - ctrl_cost
        metrics = {"reward/forward": forward, "reward/healthy": jnp.full((), 5.0, F32), "reward/ctrl": -ctrl_cost,
                   "x_position": self._com(data)[0], "x_velocity": velocity}
        return reward.astype(F32), 1.0 - healthy.astype(F32), metrics, {}


@dataclasses.dataclass(frozen=True)
class HopperRun(Task):
    """Gymnasium Hopper-v5 on Brax's hopper.xml: x-velocity + 1 healthy - 1e-3 |a|^2, ends when unhealthy.

    Brax's model moves the rootz slide from the floor to the torso (z = z_offset + qpos[1]) where
    gymnasium's has ref = 1.25 (z = qpos[1]); the observation and the health test use the torso
    height, so both read as gymnasium's. Observation [11]: height, qpos[2:] (torso angle and the
    three joints), qvel clipped to +-10. Healthy: height > 0.7, |torso angle| < 0.2 and every entry
    of (qpos[2:], qvel) (unclipped) inside (-100, 100). As in v5 (not v4) the healthy reward is paid
    only while healthy, so the terminal step earns none.
    """

    z_offset: float = 1.25
    healthy_z: tuple[float, float] = (0.7, float("inf"))
    healthy_angle: tuple[float, float] = (-0.2, 0.2)
    healthy_state: tuple[float, float] = (-100.0, 100.0)
    forward_weight: float = 1.0
    ctrl_weight: float = 1e-3
    healthy_reward: float = 1.0
    reset_noise: float = 5e-3
    metric_names: tuple[str, ...] = ("reward/forward", "reward/healthy", "reward/ctrl", "x_position", "x_velocity")

    def start(self, key):
        qpos, qvel = noisy_start(key, self.init_qpos, self.init_qpos.shape[0], self.reset_noise)  # planar: nv == nq
        return qpos, qvel, self.default_goal(key)

    def observation(self, data, goal):
        height = data.qpos[1:2] + self.z_offset
        return jnp.concatenate([height, data.qpos[2:], jnp.clip(data.qvel, -10.0, 10.0)]).astype(F32)

    def healthy(self, qpos: jax.Array, qvel: jax.Array) -> jax.Array:
        """Gymnasium's is_healthy on qpos [6], qvel [6] -> [] bool."""
        z, angle = qpos[1] + self.z_offset, qpos[2]
        state = jnp.concatenate([qpos[2:], qvel])
        ok = jnp.all((state > self.healthy_state[0]) & (state < self.healthy_state[1]))
        ok &= (z > self.healthy_z[0]) & (z < self.healthy_z[1])
        return ok & (angle > self.healthy_angle[0]) & (angle < self.healthy_angle[1])

    def reward(self, data0, data, ctrl, action, info, dt):
        velocity = (data.qpos[0] - data0.qpos[0]) / dt
        forward = self.forward_weight * velocity
        ctrl_cost = self.ctrl_weight * jnp.sum(jnp.square(action))
        healthy = self.healthy(data.qpos, data.qvel).astype(F32)
        alive = self.healthy_reward * healthy
        metrics = {"reward/forward": forward, "reward/healthy": alive, "reward/ctrl": -ctrl_cost,
                   "x_position": data.qpos[0], "x_velocity": velocity}
        return (forward + alive - ctrl_cost).astype(F32), 1.0 - healthy, metrics, {}


@dataclasses.dataclass(frozen=True)
class MazeNavigate(Task):
    """Ant maze: success ends the episode; goal (x, y) in the observation.

    success "goal_radius": torso within goal_radius of the goal cell's centre (D4RL).
    success "goal_line": torso x >= goal_line_x (the paper's back-wall goal of the block maze);
    with hallway_rows, the reward is hallway_rewards[k] of the hallway row the ant passed through
    last (info["hallway"]).
    score "success": reward 1 (or the hallway's) on success, metrics["success"] the same event.
    score "progress" (the time maze, whose goal lies beyond the learner's T): reward d(s) - d(s'),
    the metres gained along the maze's geodesic d to the goal (envs/maze_geometry.py, a torso on
    top of a wall counting as its neighbour farthest from the goal), so the return is the progress
    of the episode; metrics["success"] is 1 once the torso is realizable_progress metres along the
    geodesic from the start cell's centre (the realizable goal; docs/maze-scores.md).
    metrics["progress"] is that distance along the geodesic in every maze.
    """

    goal_xy: tuple[float, float] = (0.0, 0.0)
    scaling: float = 4.0
    start_row: int = 0
    start_col: int = 0
    success: str = "goal_radius"
    goal_radius: float = 0.5
    goal_line_x: float = 0.0
    hallway_rows: tuple[int, ...] = ()
    hallway_rewards: tuple[float, ...] = ()
    score: str = "success"
    realizable_progress: float = 0.0
    geodesic_target: np.ndarray = None  # [rows, cols, 2], maze_geometry.distance_table
    geodesic_offset: np.ndarray = None  # [rows, cols]
    start_distance: float = 0.0  # d at the start cell's centre
    reset_noise: float = 0.1
    goal_size: int = 2
    metric_names: tuple[str, ...] = ("success", "goal_distance", "progress", "x_position", "y_position")

    def start(self, key):
        k1, k2 = jax.random.split(key)
        nq = self.init_qpos.shape[0]
        qpos = jnp.asarray(self.init_qpos, F32) + jax.random.uniform(
            k1, (nq,), F32, -self.reset_noise, self.reset_noise)
        qvel = self.reset_noise * jax.random.normal(k2, (nq - 1,), F32)
        return qpos, qvel, self.default_goal(key)

    def default_goal(self, key):
        return jnp.asarray(self.goal_xy, F32)

    def observation(self, data, goal):
        return jnp.concatenate([data.qpos, data.qvel, goal]).astype(F32)

    def geodesic(self, xy: jax.Array) -> jax.Array:
        """Metres to the goal through the maze: xy [..., 2] -> [...]."""
        return maze_geometry.geodesic(self.geodesic_target, self.geodesic_offset, self.scaling,
                                      (self.start_row, self.start_col), xy)

    def _hallway(self, xy, previous):
        row = jnp.round(xy[1] / self.scaling).astype(jnp.int32) + self.start_row
        hallway = previous
        for k, r in enumerate(self.hallway_rows):
            hallway = jnp.where(row == r, k, hallway)
        return hallway.astype(jnp.int32)

    def init_info(self, data, goal):
        if not self.hallway_rows:
            return {}
        return {"hallway": self._hallway(data.qpos[:2], jnp.full((), -1, jnp.int32))}

    def reward(self, data0, data, ctrl, action, info, dt):
        xy = data.qpos[:2]
        goal = info["goal"]
        distance = jnp.linalg.norm(xy - goal)
        updates = {}
        if self.success == "goal_radius":
            reached = distance <= self.goal_radius
        else:
            reached = xy[0] >= self.goal_line_x
        value = jnp.ones((), F32)
        if self.hallway_rows:
            hallway = self._hallway(xy, info["hallway"])
            updates["hallway"] = hallway
            rewards = jnp.asarray(self.hallway_rewards, F32)
            # A state reset mid-maze with no hallway seen yet earns the lowest hallway reward.
            value = jnp.where(hallway >= 0, rewards[jnp.maximum(hallway, 0)], jnp.min(rewards))
        reached = reached.astype(F32)
        d = self.geodesic(xy)
        progress = self.start_distance - d
        if self.score == "progress":
            reward = self.geodesic(data0.qpos[:2]) - d
            success = (progress >= self.realizable_progress).astype(F32)
        else:
            reward, success = reached * value, reached
        metrics = {"success": success, "goal_distance": distance, "progress": progress,
                   "x_position": xy[0], "y_position": xy[1]}
        return reward.astype(F32), reached, metrics, updates


@dataclasses.dataclass(frozen=True)
class Reach(Task):
    """Point mass: reward -|target - position| - 0.01 |a|^2; target uniform in [-1, 1]^2, no termination."""

    goal_size: int = 2
    metric_names: tuple[str, ...] = ("goal_distance",)

    def start(self, key):
        k1, k2 = jax.random.split(key)
        qpos = jax.random.uniform(k1, (2,), F32, -1.0, 1.0)
        return qpos, jnp.zeros((2,), F32), self.default_goal(k2)

    def default_goal(self, key):
        return jax.random.uniform(key, (2,), F32, -1.0, 1.0)

    def observation(self, data, goal):
        return jnp.concatenate([data.qpos, data.qvel, goal - data.qpos]).astype(F32)

    def reward(self, data0, data, ctrl, action, info, dt):
        distance = jnp.linalg.norm(info["goal"] - data.qpos)
        reward = -distance - 0.01 * jnp.sum(jnp.square(action))
        return reward.astype(F32), _zero(), {"goal_distance": distance}, {}


def _slide_origin_z(model: mujoco.MjModel, joint: str) -> float:
    """World z of a root slide joint's body at qpos = 0 (Brax's hopper: the torso's 1.25 m)."""
    body = model.jnt_bodyid[model.joint(joint).id]
    return float(model.body_pos[body][2] + model.jnt_pos[model.joint(joint).id][2])


def make_task(spec: VariantSpec, model: mujoco.MjModel) -> Task:
    init_qpos = np.array(model.qpos0, np.float32)
    numeric = {model.numeric(i).name: np.array(model.numeric(i).data) for i in range(model.nnumeric)}
    if "init_qpos" in numeric:  # Brax's ant.xml keeps its standing pose here
        init_qpos = numeric["init_qpos"].astype(np.float32)
    if spec.task == "ant":
        return AntRun(init_qpos=init_qpos)
    if spec.task == "humanoid":
        return HumanoidRun(init_qpos=init_qpos, body_mass=np.array(model.body_mass, np.float32))
    if spec.task == "hopper":
        return HopperRun(init_qpos=init_qpos, z_offset=_slide_origin_z(model, "rootz"))
    if spec.task == "reach":
        return Reach(init_qpos=init_qpos)
    maze = spec.maze
    start_row, start_col = _find(maze, "R")
    target, offset = maze_geometry.distance_table(maze, walls="farthest")
    return MazeNavigate(
        init_qpos=init_qpos,
        goal_xy=cell_center(maze, *_find(maze, "G")),
        scaling=maze.scaling,
        start_row=start_row,
        start_col=start_col,
        success=maze.success,
        goal_radius=maze.goal_radius,
        goal_line_x=maze.goal_line_x,
        hallway_rows=maze.hallway_rows,
        hallway_rewards=maze.hallway_rewards,
        score=maze.score,
        realizable_progress=maze.realizable_progress,
        geodesic_target=target,
        geodesic_offset=offset,
        start_distance=float(offset[start_row, start_col] + np.linalg.norm(target[start_row, start_col]
                                                                           - cell_center(maze, start_row, start_col))),
    )
