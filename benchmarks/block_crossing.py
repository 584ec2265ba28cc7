"""Where the block maze's learners stop: started just short of the goal line, does each one cross?

At the paper's protocol none of GUITAR, FILTER and MM solved the block maze, and their training
episodes crossed the line x = 4.0 (which ends an episode) less and less (docs/results.md). This
puts every saved learner of a comparison folder, and pi*, in the same states of the offline data
(pi_B's own route, the states GUITAR resets to) with x in [--x-lo, 4.0), acts with mode actions as
the evaluation does for --steps steps (or to the episode's end), and reports the fraction of states
from which each crosses and where it is at the end; zero actions show what the states' own momentum does.

    python benchmarks/block_crossing.py RUN_DIR [--states 32] [--steps 200] [--from-start]

--from-start puts them at the start state instead (the evaluation's), for a whole episode, and
says how far along the maze each gets (metres of geodesic progress).

RUN_DIR is a comparison folder of antmaze_block with its ALGO/policies/ (the device's
runs-compare.tar.gz; the committed folders leave the policies out). Writes --out (JSON).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import guitar_jax as gj
from guitar_jax import compare
from guitar_jax.data import get_dataset
from guitar_jax.experiment import reference_policies
from guitar_jax.policy import load_policy

GOAL_LINE_X = 4.0  # envs/antmaze_block_expert.toml's maze.goal_line_x


def start_states(env, dataset_name: str, x_lo: float, count: int, seed: int = 0):
    """`count` states of the dataset with torso x in [x_lo, GOAL_LINE_X), drawn without replacement."""
    buf = gj.resets.from_dataset(get_dataset(dataset_name), env)
    x = np.asarray(buf.qpos[:, 0])
    rows = np.flatnonzero((x >= x_lo) & (x < GOAL_LINE_X))
    if len(rows) < count:
        raise SystemExit(f"{dataset_name}: {len(rows)} states with x in [{x_lo}, {GOAL_LINE_X}); ask for fewer --states")
    rows = np.sort(np.random.default_rng(seed).choice(rows, count, replace=False))
    return {k: jnp.asarray(np.asarray(getattr(buf, k))[rows]) for k in ("qpos", "qvel", "t", "goal")}


def make_rollout(env, network, steps: int, n: int):
    """params, states, key -> (crossed [n], final x [n], best progress [n]): mode actions from each
    of the n states until the episode ends (the line, or the env's horizon) or `steps` pass; progress
    is the maze's metres along the geodesic from the start cell (metrics["progress"]). network None
    holds the actions at 0 (what the state's own momentum does); states None draws n start states."""

    def run(params, states, key):
        keys = jax.random.split(key, n)
        if states is None:
            state = jax.vmap(env.reset)(keys)
        else:
            state = jax.vmap(env.reset_to)(states["qpos"], states["qvel"], states["t"], keys, states["goal"])
        live, crossed = jnp.ones(n, bool), jnp.zeros(n, bool)

        def body(carry, _):
            state, live, crossed, x, best = carry
            action = jnp.zeros((n, env.action_size)) if network is None else network.mode(params, state.obs)
            state = jax.vmap(env.step)(state, action)
            now_x = state.pipeline_state.qpos[:, 0]
            crossed = crossed | (live & (now_x >= GOAL_LINE_X))
            x = jnp.where(live, now_x, x)
            best = jnp.where(live, jnp.maximum(best, state.metrics["progress"]), best)
            live = live & (state.done == 0) & (state.info["t"] < env.episode_length)
            return (state, live, crossed, x, best), None

        carry = (state, live, crossed, state.pipeline_state.qpos[:, 0], state.metrics["progress"])
        (_, _, crossed, x, best), _ = jax.lax.scan(body, carry, None, length=steps)
        return crossed, x, best

    return jax.jit(run)


def summarise(crossed, x, best) -> dict:
    return {"crossed": float(np.mean(crossed)), "median_final_x": float(np.median(x)),
            "median_best_progress": float(np.median(best))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir", type=Path)
    p.add_argument("--states", type=int, default=32)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--x-lo", type=float, default=2.0)
    p.add_argument("--from-start", action="store_true",
                   help="start each rollout from the start state instead (the evaluation's), for the episode's length")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/block-crossing.json"))
    args = p.parse_args(argv)
    cfgs = compare.load_comparison(args.run_dir)
    learners = [a for a in cfgs if a not in compare.BC_ALGOS and (args.run_dir / a / "policies").is_dir()]
    if not learners:
        print(f"{args.run_dir}: no ALGO/policies/ folder (the committed folders leave them out)", file=sys.stderr)
        return 2
    cfg = cfgs[learners[0]]
    env = gj.make_env(cfg.env)
    states = None if args.from_start else start_states(env, cfg.offline_data, args.x_lo, args.states)
    key = jax.random.key(0)
    steps = env.episode_length if args.from_start else args.steps
    results = {"run_dir": str(args.run_dir), "env": cfg.env, "states": args.states, "steps": steps,
               "from": "start states" if args.from_start else cfg.offline_data,
               "x_lo": None if args.from_start else args.x_lo,
               "start_x": None if args.from_start else np.asarray(states["qpos"][:, 0]).tolist(), "policies": {}}
    rollouts = {}

    def rollout(network, params):
        run = rollouts.setdefault(repr(network), make_rollout(env, network, steps, args.states))
        return summarise(*jax.device_get(run(params, states, key)))

    for label, name, network, params in reference_policies(cfg, env):
        if label == "pi*":
            results["policies"]["pi*"] = [rollout(network, params)]
    results["policies"]["zero action"] = [rollout(None, None)]
    for algo in learners:
        rows = []
        for path in sorted((args.run_dir / algo / "policies").glob("seed*.msgpack"), key=lambda q: int(q.stem[4:])):
            network, params, _ = load_policy(path)
            rows.append({"seed": int(path.stem[4:]), **rollout(network, params)})
        results["policies"][algo] = rows
    for name, rows in results["policies"].items():
        fractions = ", ".join(f"{r['crossed']:.2f}" for r in rows)
        final_x = ", ".join(f"{r['median_final_x']:.1f}" for r in rows)
        progress = ", ".join(f"{r['median_best_progress']:.1f}" for r in rows)
        print(f"{name:>11}: crossed from {np.mean([r['crossed'] for r in rows]):.2f} of the states "
              f"(per seed: {fractions}); median final x {final_x}; median best progress (m) {progress}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
