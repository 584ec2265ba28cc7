"""Trains a shipped policy on its env's ground-truth reward with our own PPO, and records provenance.

    python -m guitar_jax.experts.train ant                      # writes guitar_jax/experts/params/ant.msgpack
    python -m guitar_jax.experts.train pointmass --out /tmp/pm  # anywhere else
    python -m guitar_jax.experts.train antmaze_umaze --time-budget 300 --steps 50000000
    python -m guitar_jax.experts.train antmaze_umaze --time-budget 300 --state-dir st  # again: resumes

With --state-dir, training resumes from the PPO state a previous call left there (experts/
resume.py) and leaves its own there, so a recipe's budget can be spread over several short calls.

The policy file's meta (and a <name>.json beside it) holds the provenance record: command, env
steps, wall-clock, device, evaluation (IQM-free plain mean over `eval_episodes` deterministic
episodes from the env's start distribution), the random policy's return, and the env fingerprint.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from guitar_jax.agents import ppo
from guitar_jax.config.load import apply_overrides, parse_sets
from guitar_jax.policy import save_policy
from guitar_jax.envs import make_env
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.evaluate import make_evaluator
from guitar_jax.experts import resume
from guitar_jax.experts.recipes import Recipe, get_recipe
from guitar_jax.resets import ResetBuffer

PARAMS_DIR = Path(__file__).resolve().parent / "params"


def build_agent(recipe: Recipe, seed: int):
    """(agent, env) of a recipe: PPO on a TrainEnv, shaped and with path starts for mazes."""
    env = make_env(recipe.env)
    resets, alpha = None, 0.0
    reward_fn = reward_params = None
    if recipe.shaping_scale is not None:
        from guitar_jax.experts.shaping import make_maze_shaping, path_starts

        if env.spec.maze is None:
            raise ValueError(f"recipe for '{recipe.env}' asks for maze shaping but the env has no maze")
        reward_fn, reward_params, _ = make_maze_shaping(env.spec.maze, recipe.shaping_scale, recipe.shaping_gamma)
        if recipe.path_start_alpha > 0:
            qpos, qvel = path_starts(env, 65_536, seed)
            resets = ResetBuffer.create(env, qpos, qvel)
            alpha = recipe.path_start_alpha
    venv = TrainEnv(env, recipe.num_envs, resets=resets, alpha=alpha)
    cfg = dataclasses.replace(recipe.ppo, total_env_steps=recipe.env_steps)
    return ppo.make(cfg, venv, reward_fn, reward_params), env


def resolve_recipe(name: str, env_steps: int | None = None, num_envs: int | None = None,
                   ppo_overrides: dict | None = None) -> Recipe:
    """Recipe `name` with the command line's changes: env steps, env batch, PPO settings
    ({"gamma": "0.99"}, as `--ppo gamma=0.99`; the provenance records the result)."""
    recipe = get_recipe(name)
    if ppo_overrides:
        ppo_cfg = apply_overrides(recipe.ppo, ppo_overrides, source="--ppo", prefix="ppo.")
        ppo_cfg.validate()
        recipe = dataclasses.replace(recipe, ppo=ppo_cfg)
    if env_steps is not None:
        recipe = dataclasses.replace(recipe, env_steps=int(env_steps))
    if num_envs is not None:
        if num_envs <= 0:
            raise ValueError(f"--num-envs must be > 0, got {num_envs}")
        recipe = dataclasses.replace(recipe, num_envs=int(num_envs))
    return recipe


def train(name: str, seed: int = 0, env_steps: int | None = None, time_budget: float | None = None,
          log_every: int = 10, log=print, num_envs: int | None = None, state_dir: Path | None = None,
          save_every: float = 600.0, ppo_overrides: dict | None = None) -> tuple:
    """Trains recipe `name`; returns (network, policy params, provenance dict).

    Stops at `env_steps` (default the recipe's) or once `time_budget` seconds of training have
    passed, whichever comes first; the provenance says which. `num_envs` overrides the recipe's
    env batch (the GPU recipes' 2048-4096 envs are too many for a CPU). `state_dir`: resume from
    the PPO state saved there (if any) and save the final one there (experts/resume.py); env steps
    count from the resumed state, and the provenance's wall-clock sums all calls. With a state_dir the
    state is also saved every `save_every` seconds of training, so a process killed mid-run (a session
    or device call cut off) loses at most that much.
    """
    recipe = resolve_recipe(name, env_steps, num_envs, ppo_overrides)
    agent, env = build_agent(recipe, seed)
    per_step = agent.config.num_unrolls * agent.config.unroll_length * recipe.num_envs

    def many(state, _):
        return agent.step(state)

    t0 = time.perf_counter()
    state = jax.jit(agent.init)(jax.random.key(seed))
    prior = {"wall_clock_s": 0.0, "compile_s": 0.0, "calls": 0}
    if state_dir is not None:
        state, record = resume.load(Path(state_dir), name, state, env.fingerprint, dataclasses.asdict(recipe.ppo))
        if record is not None:
            prior = {k: record.get(k, v) for k, v in prior.items()}
            log(f"[{name}] resumed from {Path(state_dir)} at {int(state.env_steps):,d} env steps "
                f"({prior['calls']} earlier call(s), {prior['wall_clock_s']:.0f} s)")
    n_steps = max(0, -(-(recipe.env_steps - int(state.env_steps)) // per_step))
    chunk = max(1, min(log_every, n_steps))
    run_chunk = jax.jit(lambda s: jax.lax.scan(many, s, None, length=chunk), donate_argnums=0)
    done, stopped, compile_s = 0, "env_steps", 0.0
    if n_steps > 0:
        state, metrics = run_chunk(state)
        jax.block_until_ready(state)
        compile_s = time.perf_counter() - t0
        done = chunk
        log(f"[{name}] compiled + first {chunk} steps in {compile_s:.1f} s; {per_step} env steps per PPO step")

    def totals_at(wall):  # this call's counters added to the earlier calls'
        return {"calls": prior["calls"] + 1, "wall_clock_s": prior["wall_clock_s"] + wall,
                "compile_s": prior["compile_s"] + compile_s}

    def save_state(state, wall):
        resume.save(Path(state_dir), name, state, {"name": name, "fingerprint": env.fingerprint,
                                                   "ppo": dataclasses.asdict(recipe.ppo), **totals_at(wall)})

    t_train = last_save = time.perf_counter()
    while done < n_steps:
        state, metrics = run_chunk(state)
        done += chunk
        ret = float(np.nanmean(metrics["train/episode_return"])) if np.any(metrics["train/episodes"] > 0) else float("nan")
        elapsed = time.perf_counter() - t_train
        log(f"[{name}] {int(state.env_steps):>11,d} env steps  return {ret:9.2f}  "
            f"{(done - chunk) * per_step / max(elapsed, 1e-9):,.0f} steps/s")
        if time_budget is not None and time.perf_counter() - t0 > time_budget:
            stopped = "time_budget"
            break
        if state_dir is not None and time.perf_counter() - last_save > save_every:
            save_state(state, time.perf_counter() - t0)
            last_save = time.perf_counter()
    wall = time.perf_counter() - t0
    params = agent.policy(state)
    totals = totals_at(wall)
    if state_dir is not None:
        save_state(state, wall)

    evaluate = make_evaluator(env, agent.network, recipe.eval_episodes)
    ev = jax.device_get(evaluate(params, jax.random.key(seed + 1)))
    # The stochastic policy's success too: training curves show it, and the gap says whether the mode is the weak part.
    ev_sample = jax.device_get(make_evaluator(env, agent.network, recipe.eval_episodes, deterministic=False)(
        params, jax.random.key(seed + 1)))
    rnd = jax.device_get(make_evaluator(env, None, recipe.eval_episodes)(None, jax.random.key(seed + 1)))
    device = jax.devices()[0]
    prov = {
        "name": name, "env": recipe.env, "fingerprint": env.fingerprint,
        "command": " ".join(["python -m guitar_jax.experts.train"] + sys.argv[1:]) if sys.argv[0].endswith("train.py")
        else f"guitar_jax.experts.train.train({name!r}, seed={seed})",
        "seed": seed, "env_steps": int(state.env_steps), "stopped_by": stopped,
        "wall_clock_s": round(totals["wall_clock_s"], 1), "compile_s": round(totals["compile_s"], 1),
        "calls": totals["calls"], "device": f"{device.platform}: {device.device_kind}",
        "date": datetime.date.today().isoformat(), "recipe": _recipe_dict(recipe),
        "eval_episodes": recipe.eval_episodes,
        "eval_return": float(ev["eval/return"]), "eval_return_std": float(ev["eval/return_std"]),
        "eval_episode_length": float(ev["eval/episode_length"]), "eval_success": float(ev["eval/success"]),
        "eval_return_sampled": float(ev_sample["eval/return"]), "eval_success_sampled": float(ev_sample["eval/success"]),
        "random_return": float(rnd["eval/return"]), "random_success": float(rnd["eval/success"]),
    }
    log(f"[{name}] done: {prov['env_steps']:,d} env steps in {wall:.0f} s; eval return {prov['eval_return']:.2f} "
        f"(random {prov['random_return']:.2f}), success {prov['eval_success']:.2f}, length {prov['eval_episode_length']:.0f}; "
        f"sampled actions: return {prov['eval_return_sampled']:.2f}, success {prov['eval_success_sampled']:.2f}")
    return agent.network, params, prov


def _recipe_dict(recipe: Recipe) -> dict:
    d = dataclasses.asdict(recipe)
    d["ppo"] = {k: list(v) if isinstance(v, tuple) else v for k, v in d["ppo"].items()}
    return d


def save(out_dir: Path, network, params, prov: dict) -> Path:
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{prov['name']}.msgpack"
    save_policy(path, network, params, meta=prov)
    (out_dir / f"{prov['name']}.json").write_text(json.dumps(prov, indent=2) + "\n")
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m guitar_jax.experts.train", description=__doc__.split("\n")[0])
    p.add_argument("names", nargs="+", help="recipes to train (see guitar_jax/experts/recipes.py)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="env steps (default: the recipe's)")
    p.add_argument("--time-budget", type=float, default=None, help="seconds per policy, compile included")
    p.add_argument("--num-envs", type=int, default=None, help="env batch (default: the recipe's; fewer on a CPU)")
    p.add_argument("--state-dir", type=Path, default=None,
                   help="resume from the PPO state saved here, and save the final one here (experts/resume.py)")
    p.add_argument("--save-every", type=float, default=600.0,
                   help="with --state-dir, also save the state every this many seconds of training (default 600)")
    p.add_argument("--ppo", action="append", default=[], metavar="KEY=VALUE",
                   help="override one of the recipe's PPO settings (repeatable), e.g. --ppo gamma=0.99")
    p.add_argument("--out", type=Path, default=PARAMS_DIR, help=f"folder for <name>.msgpack/.json (default {PARAMS_DIR})")
    args = p.parse_args(argv)
    ppo_overrides = parse_sets(args.ppo)
    for name in args.names:  # fail on a bad name or PPO key before any training
        resolve_recipe(name, args.steps, args.num_envs, ppo_overrides)
    for name in args.names:
        network, params, prov = train(name, args.seed, args.steps, args.time_budget,
                                      log=lambda m: print(m, flush=True), num_envs=args.num_envs,
                                      state_dir=args.state_dir, save_every=args.save_every,
                                      ppo_overrides=ppo_overrides)
        print(f"wrote {save(args.out, network, params, prov)}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
