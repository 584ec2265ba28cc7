"""What redrawing the BC roll-in pool every outer iteration costs (reset_mode bc_rollin, issue 42).

One IRL outer iteration (`algo.step`, jitted) at the cpu preset's solver (PPO on 64 envs) with
disc_every 10,240 (the preset's with --disc-every 0), timed in alternation with (a) the pool drawn once (a fixed ResetBuffer of the
same size) and (b) `resets.Rollin`, redrawn inside the step: the difference is the refresh, which
also is timed alone (`Rollin.draw`: N slots x (H - 1) BC steps). The data's values do not change
the cost: synthetic expert (s, a) and an untrained BC network of the BC preset's sizes.

    python benchmarks/rollin_refresh.py [--env pointmass] [--pools 16 64 256] [--disc-every 0]
"""

import argparse

import jax

import guitar_jax as gj
from guitar_jax.agents import bc
from guitar_jax.config import load_config
from guitar_jax.resets import Rollin

try:
    from benchmarks.common import best_times, write_result
    from benchmarks.guitar_loop import synthetic_expert
except ImportError:  # run as a script
    from common import best_times, write_result
    from guitar_loop import synthetic_expert


def measure(env_name: str, pool: int, rounds: int, disc_every: int | None) -> dict:
    env = gj.make_env(env_name)
    sets = {"num_envs": 64, "total_env_steps": 1_024_000, "disc.batch_size": 512, "rollin_states": pool,
            "alpha": 0.5, "reset_mode": "bc_rollin"}
    if disc_every:
        sets["disc_every"] = disc_every
    cfg = load_config("guitar", env_name, "cpu", sets)
    network = bc.make_network(cfg.bc, env.observation_size, env.action_size)
    rollin = Rollin(env, network, network.init(jax.random.key(0)), pool)
    expert = synthetic_expert(env)
    draw = jax.jit(rollin.draw)
    fixed = gj.irl.make(cfg, env, expert, draw(jax.random.key(1))[0])
    fresh = gj.irl.make(cfg, env, expert, rollin)
    steps = {name: jax.jit(a.step) for name, a in (("fixed", fixed), ("refreshed", fresh))}
    states = {name: a.init(jax.random.key(2)) for name, a in (("fixed", fixed), ("refreshed", fresh))}
    best = best_times({"fixed": lambda: steps["fixed"](states["fixed"]),
                       "refreshed": lambda: steps["refreshed"](states["refreshed"]),
                       "draw": lambda: draw(jax.random.key(3))}, rounds=rounds)
    return {"env": env_name, "pool": pool, "horizon": env.episode_length,
            "rollin_env_steps": pool * (env.episode_length - 1), "solver_env_steps": fixed.env_steps_per_iteration,
            "iteration_fixed_s": best["fixed"], "iteration_refreshed_s": best["refreshed"], "draw_s": best["draw"],
            "overhead": best["refreshed"] / best["fixed"] - 1.0}


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="pointmass")
    p.add_argument("--pools", type=int, nargs="+", default=[16, 64, 256])
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--disc-every", type=int, default=10_240,
                   help="solver env steps per outer iteration (0: the cpu preset's, 50,000 on hopper)")
    args = p.parse_args()
    rows = []
    for pool in args.pools:
        row = measure(args.env, pool, args.rounds, args.disc_every)
        rows.append(row)
        print(f"{row['env']} pool {pool}: iteration {row['iteration_fixed_s']:.3f} s fixed, "
              f"{row['iteration_refreshed_s']:.3f} s refreshed ({100 * row['overhead']:+.1f}%); "
              f"draw alone {row['draw_s']:.3f} s ({row['rollin_env_steps']} BC env steps vs "
              f"{row['solver_env_steps']} solver env steps)", flush=True)
    print(write_result(f"rollin_refresh-{args.env}", {"rows": rows}))


if __name__ == "__main__":
    main()
