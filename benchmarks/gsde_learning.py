"""Does gSDE pay? Plain SAC on an env's own reward, the paper's SAC settings, with and without
state-dependent exploration, the same seeds vmapped: ground-truth return against env steps,
and the cost per env step.

    python benchmarks/gsde_learning.py --env ant --steps 60000 --seeds 2
    python benchmarks/gsde_learning.py --env ant --field actor_uses_updated_critic   # any bool field

The paper (Table 1) ran SB3's SAC with gSDE on; guitar_jax's SACConfig has it off by default and
the paper preset turns it on. Writes benchmarks/results/gsde_learning-<env>.json (with --field F,
the same A/B of SACConfig.F = False / True, to <F>_learning-<env>.json).
"""

import argparse
import dataclasses
import json
import platform
import time
from pathlib import Path

import jax
import numpy as np

import guitar_jax as gj
from guitar_jax.agents import sac
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.evaluate import make_evaluator


def train(env, cfg: sac.SACConfig, num_envs: int, seeds: int, steps: int, eval_every: int, episodes: int,
          field: str = "gsde") -> dict:
    agent = sac.make(cfg, TrainEnv(env, num_envs))
    per_call = cfg.train_freq * num_envs
    calls = max(1, eval_every // per_call)

    @jax.jit
    def chunk(states):
        return jax.lax.scan(lambda s, _: (jax.vmap(agent.step)(s)[0], None), states, None, length=calls)[0]

    evaluate = make_evaluator(env, agent.network, episodes)
    ev = jax.jit(jax.vmap(lambda p, k: evaluate(p, k)["eval/return"]))
    states = jax.jit(jax.vmap(agent.init))(jax.random.split(jax.random.key(0), seeds))
    curve, wall = [], 0.0
    for _ in range(max(1, round(steps / (calls * per_call)))):
        t = time.perf_counter()
        states = jax.block_until_ready(chunk(states))
        wall += time.perf_counter() - t
        returns = np.asarray(ev(agent.policy(states), jax.random.split(jax.random.key(1), seeds)))
        curve.append({"env_steps": int(states.env_steps[0]), "returns": returns.tolist()})
        print(f"  {field}={getattr(cfg, field)} {curve[-1]['env_steps']:>8,} env steps: returns {np.round(returns, 1)} "
              f"({wall:.0f} s training incl. compile)", flush=True)
    return {field: getattr(cfg, field), "curve": curve, "train_wall_s": wall}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--steps", type=int, default=60_000)
    p.add_argument("--seeds", type=int, default=2)
    p.add_argument("--envs", type=int, default=16, help="paper preset: 16")
    p.add_argument("--eval-every", type=int, default=20_000)
    p.add_argument("--episodes", type=int, default=4)
    p.add_argument("--field", default="gsde", help="the boolean SACConfig field to compare off / on")
    p.add_argument("--out", default=None)
    args = p.parse_args(argv)

    env = gj.make_env(args.env)
    base = gj.load_config("guitar", env=args.env, preset="paper").sac  # the paper's SAC, gSDE as set there
    field = args.field
    if not isinstance(getattr(base, field, None), bool):
        bools = [f.name for f in dataclasses.fields(base) if isinstance(getattr(base, f.name), bool)]
        p.error(f"--field {field!r} is not a boolean SACConfig field; choose one of {bools}")
    runs = [train(env, dataclasses.replace(base, **{field: v}), args.envs, args.seeds, args.steps, args.eval_every,
                  args.episodes, field) for v in (False, True)]
    result = {"benchmark": f"{field}_learning", "env": args.env, "date": time.strftime("%Y-%m-%d"),
              "machine": platform.processor() or platform.machine(), "num_envs": args.envs, "seeds": args.seeds,
              "field": field, "sac": dataclasses.asdict(dataclasses.replace(base, **{field: None})), "runs": runs}
    for r in runs:
        last = r["curve"][-1]
        print(f"{field}={r[field]}: mean return {np.mean(last['returns']):.1f} at {last['env_steps']:,} env steps; "
              f"{r['train_wall_s']:.0f} s")
    out = Path(args.out or Path(__file__).parent / "results" / f"{field}_learning-{args.env}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
