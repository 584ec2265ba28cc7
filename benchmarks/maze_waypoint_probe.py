"""Can the shipped Ant expert, steered by the maze's waypoints, serve as a maze expert?

D4RL's AntMaze data came from a goal-reaching ant policy driven by a waypoint planner. This probe
builds one from the shipped `ant` expert without training:
- waypoint: the point the BFS distance table (experts/shaping.py) gives the torso's cell (the next
  cell's centre on a shortest path; the goal in the goal cell), optionally the one after it
  once within `--lookahead` metres;
- steering: the expert only runs along +x, so it is fed the observation of a world turned by
  -theta (theta = direction to the waypoint), which is exact because the floor is yaw-invariant;
- leg relabelling: Brax's ant is symmetric under quarter turns of its body (legs 1->2->3->4, ankle
  signs flipping with their axes; `--check-symmetry` verifies it against native MuJoCo steps), so
  the body frame is relabelled by k quarter turns to keep the heading error the expert sees within
  45 (+ `--band`) degrees, where it was trained.

    python benchmarks/maze_waypoint_probe.py [--env antmaze_umaze] [--sample] [--band 10] [--lookahead 2.5]

Measured (2026-12-18, 2-core AMD EPYC, 32 episodes of the U-maze from its start distribution):
success 6% with the expert's deterministic actions (most episodes stall in the last hallway: the
expert comes to rest in a crouch, upright and facing the waypoint, and stays there; the torso dips
below 0.3 m in 25%), 34% with its sampled actions (torso below 0.3 m, fallen or flipped, in 34%);
a lookahead of 1.5 / 2.5 m gave 6% / 16% (deterministic) and 34% / 34% (sampled); log in
`benchmarks/results/maze_waypoint_probe-cpu2-AMD-EPYC-2026-12-18.log`. The relabelling
itself is exact (`--check-symmetry`: 4.9e-07). So the 90% a shipped maze expert needs is out of reach with
this Ant expert (which itself ends a third of its 1000-step Ant episodes in a fall). Not used.
"""

from __future__ import annotations

import argparse

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from guitar_jax.data import load_named_policy
from guitar_jax.envs import make_env
from guitar_jax.experts.shaping import cell_index, make_maze_shaping

# One quarter turn of the body frame: primed joint i = sign[i] * joint[src[i]] (qpos order hip_1,
# ankle_1, ..., hip_4, ankle_4), and real actuator i = sign[i] * primed action[src[i]] (actuator
# order hip_4, ankle_4, hip_1, ankle_1, ..., hip_3, ankle_3).
_JOINT_SRC, _JOINT_SIGN = np.array([2, 3, 4, 5, 6, 7, 0, 1]), np.array([1, -1, 1, 1, 1, -1, 1, 1], np.float32)
_ACT_SRC, _ACT_SIGN = np.array([6, 7, 0, 1, 2, 3, 4, 5]), np.array([1, -1, 1, 1, 1, -1, 1, 1], np.float32)


def _powers(src, sign):
    """Index and sign arrays of 0..3 quarter turns, [4, 8] each."""
    s, g = [np.arange(8)], [np.ones(8, np.float32)]
    for _ in range(3):
        s.append(s[-1][src])
        g.append(g[-1][src] * sign)
    return jnp.asarray(np.stack(s)), jnp.asarray(np.stack(g))


JOINT_IDX, JOINT_SGN = _powers(_JOINT_SRC, _JOINT_SIGN)
ACT_IDX, ACT_SGN = _powers(_ACT_SRC, _ACT_SIGN)


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2)


def yaw(quat):
    w, x, y, z = quat
    return jnp.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def ant_view(qpos, qvel, theta, k):
    """Ant observation (qpos[2:], qvel) of the world turned by -theta, body relabelled k quarter turns."""
    q = _qmul((jnp.cos(-theta / 2), 0.0, 0.0, jnp.sin(-theta / 2)), tuple(qpos[3:7]))
    b = k * jnp.pi / 4  # half of k quarter turns
    q = _qmul(q, (jnp.cos(b), 0.0, 0.0, jnp.sin(b)))
    c, s = jnp.cos(-theta), jnp.sin(-theta)
    lin = jnp.stack([c * qvel[0] - s * qvel[1], s * qvel[0] + c * qvel[1], qvel[2]])  # world frame
    ck, sk = jnp.cos(-2 * b), jnp.sin(-2 * b)
    ang = jnp.stack([ck * qvel[3] - sk * qvel[4], sk * qvel[3] + ck * qvel[4], qvel[5]])  # body frame
    joints, jvel = JOINT_SGN[k] * qpos[7:][JOINT_IDX[k]], JOINT_SGN[k] * qvel[6:][JOINT_IDX[k]]
    return jnp.concatenate([qpos[2:3], jnp.stack(q), joints, lin, ang, jvel])


def real_action(action, k):
    return ACT_SGN[k] * action[ACT_IDX[k]]


def check_symmetry(trials: int = 8) -> float:
    """Max |relabel(step(s, real(a))) - step(relabel(s), a)| over random states and k (native MuJoCo)."""
    env = make_env("ant")
    model, data = env.mj_model, mujoco.MjData(env.mj_model)
    rng = np.random.default_rng(0)

    def relabel(qpos, qvel, k):
        obs = np.asarray(ant_view(jnp.asarray(qpos), jnp.asarray(qvel), 0.0, k), np.float64)
        return np.concatenate([qpos[:2], obs[:13]]), obs[13:]

    def step(qpos, qvel, ctrl):
        mujoco.mj_resetData(model, data)  # no warm start carried between the two sides
        data.qpos[:], data.qvel[:], data.ctrl[:] = qpos, qvel, ctrl
        mujoco.mj_step(model, data)
        return data.qpos.copy(), data.qvel.copy()

    worst = 0.0
    for t in range(trials):
        k = t % 4
        qpos = np.asarray(env.task.init_qpos, np.float64) + rng.uniform(-0.1, 0.1, model.nq)
        qpos[3:7] /= np.linalg.norm(qpos[3:7])
        qvel, action = rng.normal(0, 0.5, model.nv), rng.uniform(-1, 1, model.nu)
        p1, v1 = relabel(*step(qpos, qvel, np.asarray(real_action(jnp.asarray(action), k))), k)
        p2, v2 = step(*relabel(qpos, qvel, k), action)
        worst = max(worst, float(np.abs(p1 - p2).max()), float(np.abs(v1 - v2).max()))
    return worst


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="antmaze_umaze")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--sample", action="store_true", help="the expert's sampled actions (default: its mode)")
    p.add_argument("--band", type=float, default=10.0, help="hysteresis of the relabelling, degrees past 45")
    p.add_argument("--lookahead", type=float, default=0.0, help="aim one waypoint further within this many metres")
    p.add_argument("--check-symmetry", action="store_true")
    args = p.parse_args(argv)
    if args.check_symmetry:
        print(f"quarter-turn relabelling vs native MuJoCo steps: max abs difference {check_symmetry():.1e}")
        return 0
    env, expert = make_env(args.env), load_named_policy("ant")
    _, table, info = make_maze_shaping(env.spec.maze, scale=1.0, gamma=1.0)  # only its waypoint table is used
    n = args.episodes

    def cell_target(xy):
        return table["target"][cell_index(info, table, xy)]

    def act(obs, k_prev, key):
        qpos, qvel = obs[:15], obs[15:29]
        aim = cell_target(qpos[:2])
        aim = jnp.where(jnp.linalg.norm(aim - qpos[:2]) < args.lookahead, cell_target(aim), aim)
        theta = jnp.arctan2(aim[1] - qpos[1], aim[0] - qpos[0])
        psi = yaw(tuple(qpos[3:7]))
        seen = lambda k: (psi - theta + k * jnp.pi / 2 + jnp.pi) % (2 * jnp.pi) - jnp.pi
        keep = (k_prev >= 0) & (jnp.abs(seen(k_prev)) < np.radians(45 + args.band))
        k = jnp.where(keep, k_prev, jnp.round((theta - psi) / (jnp.pi / 2)).astype(jnp.int32) % 4)
        view = ant_view(qpos, qvel, theta, k)
        a = expert.network.sample(expert.params, view, key)[0] if args.sample else expert.network.mode(expert.params, view)
        return real_action(a, k), k

    @jax.jit
    def run(key):
        state = jax.vmap(env.reset)(jax.random.split(key, n))

        def body(carry, key):
            state, k, alive, success, low = carry
            action, k = jax.vmap(act)(state.obs, k, jax.random.split(key, n))
            state = jax.vmap(env.step)(state, action)
            success = jnp.maximum(success, alive * state.metrics["success"])
            low = jnp.minimum(low, jnp.where(alive > 0, state.pipeline_state.qpos[:, 2], 1.0))
            return (state, k, alive * (1 - state.done), success, low), None

        init = (state, jnp.full(n, -1, jnp.int32), jnp.ones(n), jnp.zeros(n), jnp.ones(n))
        (_, _, _, success, low), _ = jax.lax.scan(body, init, jax.random.split(key, env.episode_length))
        return success, low

    success, low = jax.device_get(run(jax.random.key(0)))
    print(f"{args.env}: success {success.mean():.0%} of {n} ({'sampled' if args.sample else 'deterministic'} "
          f"actions, band {args.band}, lookahead {args.lookahead}); torso below 0.3 m in {np.mean(low < 0.3):.0%}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
