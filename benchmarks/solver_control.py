"""The solver alone on the true reward: a control for the IRL rows at the paper's protocol.

At the paper preset on `ant_long_legs` both GUITAR and MM end near a tenth of pi*'s return after
1M env steps (docs/results.md). This asks whether the solver itself, SAC with the preset's
hyperparameters, gets further with the env's own reward in the same env steps on the same body:
if it does not, the IRL learners are bounded by the solver's budget, not by their rewards or
resets. The solver, its env layout (terminations, auto-reset) and its evaluation are the IRL
loop's (`irl.loop`), without the discriminator and the learner episodes; seeds are vmapped.
pi*'s and a random policy's returns come from the same evaluator.

    python benchmarks/solver_control.py --env ant_long_legs --seeds 5 --set num_envs=16 --set sac.train_freq=4
    python benchmarks/solver_control.py --env pointmass --preset cpu --steps 20000   # a quick check

Writes OUT/metrics.jsonl (one row per evaluation) and OUT/summary.json (final IQM with its 95%
stratified-bootstrap interval, pi* and random), and prints the final row.
"""

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import jax
import numpy as np

import guitar_jax as gj
from guitar_jax.agents import sac
from guitar_jax.config import load_config, parse_sets
from guitar_jax.data import load_named_policy
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.evaluate import make_evaluator
from guitar_jax.irl import loop


def make(cfg):
    """(agent, env): SAC on the learner env with the env's reward, laid out as the IRL loop's."""
    if cfg.solver != "sac":
        raise SystemExit(f"error: the control runs SAC; {cfg.env} at the {cfg.preset} preset uses {cfg.solver} "
                         "(the mazes' TD3+BC): pass --set solver=sac or another env")
    env = gj.make_env(cfg.env)
    venv = TrainEnv(env, cfg.num_envs, terminations=cfg.learner_terminations, auto_reset=loop.auto_reset_mode(cfg))
    return sac.make(dataclasses.replace(cfg.sac, total_env_steps=cfg.total_env_steps), venv), env


def references(cfg, env, key) -> dict:
    """pi*'s and a random policy's returns on the learner env, cfg.reference_episodes episodes each."""
    out = {"random": float(make_evaluator(env, None, cfg.reference_episodes)(None, key)["eval/return"])}
    pi_star = load_named_policy(cfg.realizable_policy)
    out["pi*"] = float(make_evaluator(env, pi_star.network, cfg.reference_episodes)(pi_star.params, key)["eval/return"])
    return out


def run(cfg, out: Path) -> dict:
    from guitar_jax.stats import iqm_interval  # rliable's import is slow; only the summary needs it

    agent, env = make(cfg)
    per_call = loop.solver_steps_per_call(cfg, cfg.num_envs)
    calls = max(1, min(cfg.eval_every, cfg.total_env_steps) // per_call)
    n_evals = max(1, math.ceil(cfg.total_env_steps / (calls * per_call)))
    k_init, k_eval, k_ref = jax.random.split(jax.random.key(cfg.seed), 3)
    refs = references(cfg, env, k_ref)
    print(f"[solver_control] {cfg.env}: pi* {refs['pi*']:.1f}, random {refs['random']:.1f}; SAC on the true reward, "
          f"{cfg.seeds} seeds, {n_evals} periods of {calls * per_call:,} env steps", flush=True)
    states = jax.jit(jax.vmap(agent.init))(jax.random.split(k_init, cfg.seeds))
    chunk = jax.jit(jax.vmap(lambda s: jax.lax.scan(lambda c, _: agent.step(c), s, None, length=calls)),
                    donate_argnums=0)
    evaluator = jax.jit(jax.vmap(make_evaluator(env, agent.network, cfg.eval_episodes)))
    out.mkdir(parents=True, exist_ok=True)
    t_start, rows = time.time(), []
    with open(out / "metrics.jsonl", "w") as f:
        for i in range(n_evals):
            states, _ = chunk(states)
            ev = evaluator(jax.vmap(agent.policy)(states), jax.random.split(jax.random.fold_in(k_eval, i), cfg.seeds))
            returns = [float(r) for r in np.asarray(ev["eval/return"])]
            rows.append({"env_steps": int(np.asarray(states.env_steps)[0]), "eval/returns": returns,
                         "eval/return": float(np.mean(returns)), "time/wall_s": time.time() - t_start})
            f.write(json.dumps(rows[-1]) + "\n")
            f.flush()
            print(f"[solver_control] {rows[-1]['env_steps']:,} env steps: mean return {rows[-1]['eval/return']:.1f} "
                  f"({rows[-1]['time/wall_s']:.0f} s)", flush=True)
    point, lo, hi = iqm_interval(rows[-1]["eval/returns"])
    summary = {"env": cfg.env, "preset": cfg.preset, "seeds": cfg.seeds, "env_steps": rows[-1]["env_steps"],
               "returns": rows[-1]["eval/returns"], "iqm": point, "iqm_ci95": [lo, hi], "references": refs,
               "wall_clock_s": time.time() - t_start, "device": jax.devices()[0].device_kind,
               "config": json.loads(cfg.to_json())}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"[solver_control] final IQM {point:.1f} [{lo:.1f}, {hi:.1f}] (pi* {refs['pi*']:.1f}); {out}", flush=True)
    return summary


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant_long_legs")
    p.add_argument("--preset", default="paper")
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--steps", type=int, default=None, help="env steps per seed (default the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", type=Path, default=None, help="default runs/solver_control-ENV")
    args = p.parse_args(argv)
    overrides = {**parse_sets(args.set), "seeds": args.seeds}
    if args.steps is not None:
        overrides["total_env_steps"] = args.steps
    cfg = load_config("mm", env=args.env, preset=args.preset, overrides=overrides)
    run(cfg, args.out or Path("runs") / f"solver_control-{args.env}")


if __name__ == "__main__":
    main()
