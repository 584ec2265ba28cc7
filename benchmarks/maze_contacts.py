"""The ant mazes' contact limit (`physics.max_contact_points`): is it exact, and what does it buy?

    python benchmarks/maze_contacts.py [--env antmaze_umaze] [--limits 16 24 32] [--batch 512]

Exactness: B ants are placed uniformly over the maze's free cells (up to the cell edges, so some
start pressed into a wall) and driven by random actions for 100 env steps with every contact
(the env without the limit); at every 10th step, the state's accelerations (`mjx.forward` qacc)
with each limit are compared with the unlimited model's. A limit at or above the largest number of
contacts touching at once gives the same accelerations up to float32 round-off.
Speed: env steps/s (5 substeps each) of `jit(vmap(mjx.step))` in a scan, each limit beside the
unlimited model, timed in alternation in one run (best of 5).
"""

import argparse
import dataclasses
import time

import guitar_jax  # noqa: F401  (its XLA:CPU flag, as in every other benchmark)
import jax
import jax.numpy as jnp
import numpy as np
from mujoco import mjx

from guitar_jax.envs import make_env
from guitar_jax.envs.build import build_model, cell_center
from guitar_jax.envs.spec import load_spec

try:
    from benchmarks.common import best_times, machine, write_result
except ImportError:  # run as a script
    from common import best_times, machine, write_result


def model_with_limit(name: str, k: int | None):
    return build_model(dataclasses.replace(load_spec(name), max_contact_points=k))


def spread_starts(env, maze, batch: int, key):
    """qpos, qvel of start states moved to uniform (x, y) over the free cells, walls' edges included."""
    free = jnp.array([cell_center(maze, i, j) for i, row in enumerate(maze.map) for j, c in enumerate(row) if c != "1"])
    k1, k2, k3 = jax.random.split(key, 3)
    qpos, qvel, _ = jax.vmap(env.sample_start)(jax.random.split(k1, batch))
    cells = free[jax.random.randint(k2, (batch,), 0, len(free))]
    offset = jax.random.uniform(k3, (batch, 2), minval=-maze.scaling / 2, maxval=maze.scaling / 2)
    return qpos.at[:, :2].set(cells + offset), qvel


def rollout(mx, nu: int, substeps: int, steps: int):
    """jit(d, key) -> (d, (touching contacts, qpos, qvel, ctrl) per env step); random actions."""
    def env_step(d, key):
        u = jax.random.uniform(key, (d.qpos.shape[0], nu), minval=-1, maxval=1)
        d = jax.vmap(lambda d, u: jax.lax.fori_loop(0, substeps, lambda _, d: mjx.step(mx, d), d.replace(ctrl=u)))(d, u)
        return d, (jnp.sum(d._impl.contact.dist < 0, axis=-1), d.qpos, d.qvel, d.ctrl)
    return jax.jit(lambda d, key: jax.lax.scan(env_step, d, jax.random.split(key, steps)))


def forward_batch(mx, qpos, qvel):
    return jax.vmap(lambda q, v: mjx.forward(mx, mjx.make_data(mx).replace(qpos=q, qvel=v)))(qpos, qvel)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="antmaze_umaze")
    p.add_argument("--limits", type=int, nargs="+", default=[16, 24, 32])
    p.add_argument("--batch", type=int, default=512, help="ants in the exactness rollout")
    p.add_argument("--speed-batch", type=int, default=256)
    p.add_argument("--speed-steps", type=int, default=20, help="env steps per timed rollout")
    args = p.parse_args()
    env, spec = make_env(args.env), load_spec(args.env)
    full = model_with_limit(args.env, None)
    mx_full = mjx.put_model(full)
    qpos, qvel = spread_starts(env, spec.maze, args.batch, jax.random.key(0))
    _, (touching, qp, qv, ct) = rollout(mx_full, full.nu, spec.substeps, 100)(
        forward_batch(mx_full, qpos, qvel), jax.random.key(1))
    touching = np.asarray(touching)
    print(f"{args.env}: {mjx.make_data(mx_full)._impl.contact.dist.shape[0]} contacts without a limit; touching at "
          f"once over {touching.size:,d} states: max {touching.max()}, 99.9th percentile {np.percentile(touching, 99.9):.0f}")
    every = slice(0, 100, 10)
    qp, qv, ct = (np.asarray(x[every]).reshape(-1, x.shape[-1]) for x in (qp, qv, ct))
    qacc = jax.jit(jax.vmap(lambda m, q, v, c: mjx.forward(m, mjx.make_data(m).replace(qpos=q, qvel=v, ctrl=c)).qacc,
                            in_axes=(None, 0, 0, 0)))
    reference = np.asarray(qacc(mx_full, qp, qv, ct))

    # Speed: every model's rollout, timed in alternation in one run.
    keys = jax.random.split(jax.random.key(2), args.speed_batch)
    sq, sv, _ = jax.vmap(env.sample_start)(keys)
    rows, timed = [], {}
    for k in [None, *args.limits]:
        model = full if k is None else model_with_limit(args.env, k)
        mx = mjx.put_model(model)
        row = {"env": args.env, "max_contact_points": k, "contacts": int(mjx.make_data(mx)._impl.contact.dist.shape[0])}
        if k is not None:
            err = np.abs(np.asarray(qacc(mx, qp, qv, ct)) - reference).max(axis=1) / (np.abs(reference).max(axis=1) + 1.0)
            row.update(states=len(err), max_rel_qacc_error=float(err.max()), states_off_by_1e3=int((err > 1e-3).sum()))
        roll, d0 = rollout(mx, model.nu, spec.substeps, args.speed_steps), forward_batch(mx, sq, sv)
        timed[str(k)] = lambda roll=roll, d0=d0: roll(d0, jax.random.key(3))
        rows.append(row)
    best = best_times(timed)
    for row in rows:
        row["env_steps_per_s"] = args.speed_batch * args.speed_steps / best[str(row["max_contact_points"])]
        print(row, flush=True)
    base = rows[0]["env_steps_per_s"]
    print(f"\n| env | max_contact_points | contacts | env steps/s (B={args.speed_batch}) | vs unlimited | max rel. qacc error | states off by > 1e-3 |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['env']} | {r['max_contact_points'] or 'all'} | {r['contacts']} | {r['env_steps_per_s']:,.0f} | "
              f"{r['env_steps_per_s'] / base:.2f}x | {r.get('max_rel_qacc_error', 0):.1e} | {r.get('states_off_by_1e3', 0)} of "
              f"{r.get('states', len(qp))} |")
    write_result(f"maze_contacts-{args.env}", {"machine": machine(), "touching_max": int(touching.max()),
                                               "touching_states": int(touching.size), "rows": rows})


if __name__ == "__main__":
    main()
