"""Env steps/s of the full GUITAR loop (`guitar_jax.irl.make`) with PPO as the solver.

The config is `load_config("guitar", env)` with `solver = "ppo"`, `num_envs = N` and PPO's
batch layout (default: PPOConfig's, Brax's Ant setting: unroll 5, 16 unrolls, 32 minibatches,
4 epochs), on data-free inputs as benchmarks/guitar_loop.py (synthetic expert (s, a), a reset
buffer of start states at random t, alpha 0.5). One outer iteration (`algo.step`, jitted, state
donated) is `calls` PPO calls (`calls * N * unroll * unrolls` env steps, which is the
iteration's disc_every), then `learner_trajectories` learner episodes from the start
distribution and one discriminator update.

Two budgets (calls = 1 and 3) are timed in alternation (median over `repeats` rounds of their paired difference), which
separates the cost of a PPO call from the per-iteration overhead (learner episodes + discriminator
update: H = 1000 sequential env steps, so on a GPU it is latency-bound and does not shrink with N).
The loop's env steps/s is reported at the larger budget and projected to `--disc-every`.

    python benchmarks/guitar_ppo.py [--env ant] [--envs 256] [--unroll 5] [--unrolls 16]
                                    [--minibatches 32] [--epochs 4] [--disc-every 1000000]
"""

import argparse
import time

import jax
import numpy as np

import guitar_jax as gj
from guitar_jax.agents.ppo import PPOConfig
from guitar_jax.config import load_config

# Brax's Ant layout, which PPOConfig's defaults hold; the suite's row 3 uses it too.
LAYOUT_KEYS = ("unroll_length", "num_unrolls", "num_minibatches", "num_updates_per_batch")
DEFAULT_LAYOUT = {k: getattr(PPOConfig(), k) for k in LAYOUT_KEYS}


def describe(layout: dict) -> str:
    return (f"unroll {layout['unroll_length']} x {layout['num_unrolls']}, {layout['num_minibatches']} minibatches, "
            f"{layout['num_updates_per_batch']} epochs")

try:
    from benchmarks.env_throughput import reset_buffer
    from benchmarks.guitar_loop import split_call_and_overhead, synthetic_expert, time_alternating
except ImportError:  # run as a script
    from env_throughput import reset_buffer
    from guitar_loop import split_call_and_overhead, synthetic_expert, time_alternating


def make_config(env_name: str, num_envs: int, calls: int, layout: dict, learner_source: str = "episodes"):
    per_call = num_envs * layout["unroll_length"] * layout["num_unrolls"]
    return load_config("guitar", env=env_name, overrides={
        "solver": "ppo", "num_envs": num_envs, "disc_every": calls * per_call, "learner_source": learner_source,
        **{f"ppo.{k}": v for k, v in layout.items()}})


def build(env, env_name, num_envs, calls, layout, expert, resets, learner_source="episodes") -> dict:
    cfg = make_config(env_name, num_envs, calls, layout, learner_source)
    algo = gj.irl.make(cfg, env, expert=expert, resets=resets)
    t0 = time.perf_counter()
    state = jax.jit(algo.init)(jax.random.key(0))
    step = jax.jit(algo.step, donate_argnums=0).lower(state).compile()
    return {"step": step, "state": state, "calls": calls, "compile_s": time.perf_counter() - t0,
            "env_steps": algo.env_steps_per_iteration, "learner_trajectories": cfg.learner_trajectories,
            "disc_batch": cfg.disc.batch_size, "times_s": [], "finite_key": "train/policy_loss"}


def measure(env_name: str, num_envs: int, layout: dict, repeats: int = 5, disc_every: int = 1_000_000,
            budgets=(1, 3), learner_source: str = "episodes") -> dict:
    """learner_source: the config's ("episodes": the paper's sequential learner episodes after the
    PPO calls; "rollout": start-only envs of the PPO batch, irl/loop.py)."""
    env = gj.make_env(env_name)
    expert, resets = synthetic_expert(env), reset_buffer(env)
    lo, hi = (build(env, env_name, num_envs, k, layout, expert, resets, learner_source) for k in budgets)
    time_alternating([lo, hi], repeats)
    per_call_s, overhead_s = split_call_and_overhead(lo, hi)
    per_call = lo["env_steps"] // lo["calls"]
    calls = max(1, disc_every // per_call)
    projected = calls * per_call / (calls * per_call_s + overhead_s)
    measured = hi["env_steps"] / hi["iteration_s"]
    row = {
        "env": env_name, "num_envs": num_envs, "layout": layout, "device": jax.devices()[0].device_kind,
        "learner_source": learner_source,
        "env_steps_per_call": per_call, "solver_call_s": per_call_s, "solver_env_steps_per_s": per_call / per_call_s,
        "overhead_s_per_iteration": overhead_s, "measured_disc_every": hi["env_steps"],
        "measured_env_steps_per_s": measured, "projected_disc_every": calls * per_call,
        "projected_env_steps_per_s": projected, "compile_s": [lo["compile_s"], hi["compile_s"]],
        "iteration_s": [lo["iteration_s"], hi["iteration_s"]], "repeats": repeats,
    }
    print(f"  guitar loop (ppo, learner {learner_source}) {env_name} N={num_envs}: PPO call {per_call_s:.3f} s ({per_call} env steps, "
          f"{row['solver_env_steps_per_s']:,.0f}/s), overhead {overhead_s:.3f} s/iteration -> "
          f"{measured:,.0f} env steps/s at disc_every {hi['env_steps']}, {projected:,.0f} at {calls * per_call}",
          flush=True)
    return row


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--unroll", type=int, default=DEFAULT_LAYOUT["unroll_length"])
    p.add_argument("--unrolls", type=int, default=DEFAULT_LAYOUT["num_unrolls"])
    p.add_argument("--minibatches", type=int, default=DEFAULT_LAYOUT["num_minibatches"])
    p.add_argument("--epochs", type=int, default=DEFAULT_LAYOUT["num_updates_per_batch"])
    p.add_argument("--disc-every", type=int, default=1_000_000, help="disc_every of the projected figure")
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--learner-source", default="episodes", choices=("episodes", "rollout"),
                   help="where the discriminator's learner samples come from (config learner_source)")
    args = p.parse_args(argv)
    layout = {"unroll_length": args.unroll, "num_unrolls": args.unrolls, "num_minibatches": args.minibatches,
              "num_updates_per_batch": args.epochs}
    row = measure(args.env, args.envs, layout, args.repeats, args.disc_every, learner_source=args.learner_source)
    print({k: v for k, v in row.items() if k != "layout"})
    return 0 if np.isfinite(row["measured_env_steps_per_s"]) else 1


if __name__ == "__main__":
    raise SystemExit(main())
