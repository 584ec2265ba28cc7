"""Env steps/s of the full GUITAR loop (`guitar_jax.irl.make`) with SAC at the paper's update-to-data ratio.

The config is `load_config("guitar", env, preset="paper")` (SAC, paper hyperparameters) with
`num_envs = N`, `sac.train_freq * N = sac.grad_steps` (UTD 1, as paper.toml's 4 x 16 = 64),
`sac.learning_starts = 0` (every timed call takes its gradient steps) and data-free inputs:
synthetic expert (s, a) of the env's sizes and a reset buffer of start states at random t
(alpha 0.5); the loop's speed does not depend on the data's values.

One outer iteration (`algo.step`, jitted, state donated) is `calls` solver calls followed by the
learner rollout and the discriminator update. Its time is t(calls) = calls * c + o. Timing two
budgets (calls = 1 and 3, two compiles, timed in alternation) gives the solver call c and the per-iteration overhead o
apart; the loop's env steps/s at the paper's disc_every (10,000 env steps per discriminator
update) is then per_iteration / (calls * c + o). For other N one budget is timed and the
overhead, which does not depend on N (its sizes are fixed by learner_trajectories and the
discriminator batch), is taken from the two-budget N.

    python benchmarks/guitar_loop.py [--env ant] [--envs 1 16 64]
    python benchmarks/guitar_loop.py --envs 16 --both-solvers   # the paper preset's cost in the loop
"""

import argparse
import os
import time

import jax
import jax.numpy as jnp
import numpy as np

import guitar_jax as gj
from guitar_jax.config import load_config
from guitar_jax.irl.discriminator import Batch

try:
    from benchmarks.common import write_result
    from benchmarks.env_throughput import reset_buffer
except ImportError:  # run as a script
    from common import write_result
    from env_throughput import reset_buffer

PAPER_DISC_EVERY = 10_000
GRAD_STEPS_PER_CALL = 64  # paper.toml: train_freq 4 x 16 envs = 64 = grad_steps


def utd1_sizes(num_envs: int) -> tuple[int, int]:
    """(train_freq, grad_steps) with train_freq * num_envs = grad_steps (UTD 1), keeping the
    paper's 64 transitions and gradient steps per call where num_envs divides 64."""
    train_freq = max(1, GRAD_STEPS_PER_CALL // num_envs)
    return train_freq, train_freq * num_envs


def synthetic_expert(env, n: int = 10_000, seed: int = 0) -> Batch:
    rng = np.random.default_rng(seed)
    return Batch(obs=jnp.asarray(rng.normal(size=(n, env.observation_size)), jnp.float32),
                 action=jnp.asarray(rng.uniform(-1, 1, size=(n, env.action_size)), jnp.float32))


# SAC as Brax's sac.train runs it (Adam at a constant lr, no gSDE), for a like-for-like row
# against Brax's plain RL; what the paper preset's optimistic Adam and gSDE cost in the loop is
# within this machine's noise (README; --both-solvers measures it).
BRAX_SOLVER = {"sac.optimistic": False, "sac.lr_schedule": "constant", "sac.gsde": False}


def make_config(env_name: str, num_envs: int, calls: int, overrides: dict | None = None):
    train_freq, grad_steps = utd1_sizes(num_envs)
    return load_config("guitar", env=env_name, preset="paper", overrides={
        "num_envs": num_envs, "sac.train_freq": train_freq, "sac.grad_steps": grad_steps,
        "sac.learning_starts": 0, "disc_every": calls * train_freq * num_envs, **(overrides or {}),
    })


def build(env, env_name: str, num_envs: int, calls: int, expert, resets, overrides: dict | None = None) -> dict:
    """The compiled outer iteration of `calls` solver calls, its first state, and its sizes."""
    cfg = make_config(env_name, num_envs, calls, overrides)
    algo = gj.irl.make(cfg, env, expert=expert, resets=resets)
    assert algo.env_steps_per_iteration == calls * cfg.sac.train_freq * num_envs
    t0 = time.perf_counter()
    state = jax.jit(algo.init)(jax.random.key(0))
    step = jax.jit(algo.step, donate_argnums=0).lower(state).compile()
    return {"step": step, "state": state, "calls": calls, "compile_s": time.perf_counter() - t0,
            "env_steps": algo.env_steps_per_iteration, "grad_steps": calls * cfg.sac.grad_steps,
            "train_freq": cfg.sac.train_freq, "grad_steps_per_call": cfg.sac.grad_steps,
            "batch_size": cfg.sac.batch_size, "disc_batch": cfg.disc.batch_size,
            "learner_trajectories": cfg.learner_trajectories, "times_s": []}


def run_once(b: dict) -> float:
    t = time.perf_counter()
    b["state"], metrics = b["step"](b["state"])
    jax.block_until_ready(b["state"])
    dt = time.perf_counter() - t
    b["times_s"].append(dt)
    b["finite"] = bool(np.isfinite(float(metrics[b.get("finite_key", "train/critic_loss")])))
    return dt


def time_alternating(builds: list[dict], repeats: int) -> None:
    """One warm-up run of each, then `repeats` rounds in alternation; the median round counts.

    Alternation means a burst of load on the shared machine hits every budget alike, so their
    difference (the solver call) stays meaningful; the median (as Brax's and our trainers' steady
    figures in brax_peer.py) keeps one lucky or unlucky round from setting it.
    """
    for b in builds:
        run_once(b)
    for _ in range(repeats):
        for b in builds:
            run_once(b)
    for b in builds:
        b["iteration_s"] = float(np.median(b["times_s"][1:]))


def round_call_s(lo: dict, hi: dict, t_lo: float, t_hi: float) -> float:
    """Seconds per solver call from one alternation round's times of the two budgets."""
    return (t_hi - t_lo) / (hi["calls"] - lo["calls"])


def split_call_and_overhead(lo: dict, hi: dict, start: int = 1) -> tuple[float, float]:
    """(seconds per solver call, seconds of per-iteration overhead) from two budgets timed in
    alternation, rounds from index `start` of their times_s. The call is the median over rounds
    of that round's (hi - lo) / (hi calls - lo calls): the two runs of a round are seconds apart,
    so a change of machine load between rounds cancels, where the difference of the two budgets'
    medians does not (a load that fell during one row-5 run made it 0.20 s per call, 309 env
    steps/s, against 0.27-0.29 s from its paired rounds)."""
    pairs = list(zip(lo["times_s"][start:], hi["times_s"][start:]))
    per_call = float(np.median([round_call_s(lo, hi, l, h) for l, h in pairs]))
    per_call = max(per_call, 1e-9)
    overhead = max(float(np.median([l for l, _ in pairs])) - lo["calls"] * per_call, 0.0)
    return per_call, overhead


def round_rates(lo: dict, hi: dict, num_envs: int, rounds) -> list[float]:
    """The loop's env steps/s (project() at the paper's disc_every) from each alternation round
    index in `rounds` alone: that round's (hi - lo) gives the solver call, its lo the overhead."""
    rates = []
    for i in rounds:
        l, h = lo["times_s"][i], hi["times_s"][i]
        per_call = max(round_call_s(lo, hi, l, h), 1e-9)
        rates.append(project(num_envs, per_call, max(l - lo["calls"] * per_call, 0.0))["env_steps_per_s"])
    return rates


def summary(b: dict) -> dict:
    return {k: v for k, v in b.items() if k not in ("step", "state")}


def project(num_envs: int, per_call_s: float, overhead_s: float, disc_every: int = PAPER_DISC_EVERY) -> dict:
    """Env steps/s and seconds per env and gradient step of the loop at `disc_every`."""
    train_freq, grad_steps = utd1_sizes(num_envs)
    per_call = train_freq * num_envs
    calls = max(1, disc_every // per_call)
    seconds = calls * per_call_s + overhead_s
    return {"disc_every": calls * per_call, "env_steps_per_s": calls * per_call / seconds,
            "s_per_env_step": seconds / (calls * per_call), "s_per_grad_step": seconds / (calls * grad_steps)}


def measure(env_name: str, sizes, anchor: int | None = None, repeats: int = 2, anchor_calls=(1, 3),
            overhead: float | None = None, keep: dict | None = None, overrides: dict | None = None) -> dict:
    """Loop cost for every N in `sizes`; two budgets (`anchor_calls`) at `anchor` (default: 16
    if present, else the first size) separate the solver call from the per-iteration overhead,
    unless `overhead` (seconds per iteration, measured earlier on this env) is given. With a
    dict `keep`, the anchor's two compiled budgets stay in keep["builds"] for `retime`.
    `overrides`: config overrides on top of the paper preset (e.g. BRAX_SOLVER)."""
    env = gj.make_env(env_name)
    expert, resets = synthetic_expert(env), reset_buffer(env)
    sizes = list(sizes)
    if overhead is None:
        anchor = anchor if anchor is not None else (16 if 16 in sizes else sizes[0])
        order = [anchor] + [n for n in sizes if n != anchor]
    else:
        anchor, order = None, sizes
    rows = {}
    for n in order:
        train_freq, grad_steps = utd1_sizes(n)
        per_call = train_freq * n
        if n == anchor:
            lo, hi = (build(env, env_name, n, k, expert, resets, overrides) for k in anchor_calls)
            time_alternating([lo, hi], max(5, repeats))  # a call costs about the overhead: more rounds
            per_call_s, overhead = split_call_and_overhead(lo, hi)
            timed = [lo, hi]
            if keep is not None:
                keep["builds"] = [lo, hi]
        else:
            # Two calls where a call is short, so an error in the overhead weighs half as much.
            one = build(env, env_name, n, 2 if grad_steps <= GRAD_STEPS_PER_CALL else 1, expert, resets, overrides)
            time_alternating([one], repeats)
            per_call_s = max((one["iteration_s"] - overhead) / one["calls"], 1e-9)
            timed = [one]
        measured = timed[-1]
        rows[n] = {
            "env": env_name, "num_envs": n, "train_freq": train_freq, "grad_steps_per_call": grad_steps,
            "utd": grad_steps / per_call, "solver_call_s": per_call_s,
            "solver_s_per_env_step": per_call_s / per_call, "solver_s_per_grad_step": per_call_s / grad_steps,
            "overhead_s_per_iteration": overhead, "overhead_from": anchor,
            "measured_env_steps_per_s": measured["env_steps"] / measured["iteration_s"],
            "measured_disc_every": measured["env_steps"],
            "paper": project(n, per_call_s, overhead),
            "timed": [summary(b) for b in timed],
        }
        del timed
        print(f"  guitar loop {env_name} N={n}: solver call {per_call_s:.3f} s ({per_call} env steps, {grad_steps} grad "
              f"steps), overhead {overhead:.3f} s/iteration -> {rows[n]['paper']['env_steps_per_s']:.1f} env steps/s "
              f"at disc_every {rows[n]['paper']['disc_every']}", flush=True)
    return {"env": env_name, "anchor": anchor, "overrides": overrides or {}, "rows": [rows[n] for n in sizes]}


def retime(builds: list[dict], num_envs: int, repeats: int = 5) -> dict:
    """The anchor's two budgets timed again now (alternating, median of `repeats` new rounds):
    the loop's figure next to a reference measured just before, under the same machine load."""
    lo, hi = builds
    start = [len(b["times_s"]) for b in builds]
    for _ in range(repeats):
        for b in builds:
            run_once(b)
    t_lo, t_hi = (float(np.median(b["times_s"][i:])) for b, i in zip(builds, start))
    assert start[0] == start[1], "the two budgets are timed in alternation"
    per_call_s, overhead = split_call_and_overhead(lo, hi, start[0])
    return {"num_envs": num_envs, "solver_call_s": per_call_s, "overhead_s_per_iteration": overhead,
            "iteration_s": [t_lo, t_hi], "paper": project(num_envs, per_call_s, overhead)}


def compare_configs(env_name: str, num_envs: int, repeats: int, variants: dict) -> tuple[dict, dict]:
    """The loop under each of `variants` (name -> config overrides or None), all budgets (1 and 3
    solver calls of every variant) timed in alternation in one process, so that load drift hits
    them alike. Returns (per variant: call, overhead and the projection to the paper's
    disc_every; per variant: its two builds)."""
    env = gj.make_env(env_name)
    expert, resets = synthetic_expert(env), reset_buffer(env)
    builds = {name: [build(env, env_name, num_envs, k, expert, resets, ov) for k in (1, 3)]
              for name, ov in variants.items()}
    time_alternating([b for bs in builds.values() for b in bs], repeats)
    out = {}
    for name, (lo, hi) in builds.items():
        per_call_s, overhead = split_call_and_overhead(lo, hi)
        out[name] = {"solver_call_s": per_call_s, "overhead_s_per_iteration": overhead,
                     **project(num_envs, per_call_s, overhead)}
        print(f"  {name:12s} N={num_envs}: solver call {per_call_s:.3f} s, overhead {overhead:.3f} s/iteration -> "
              f"{out[name]['env_steps_per_s']:.1f} env steps/s at disc_every {out[name]['disc_every']}", flush=True)
    return out, builds


def compare_solvers(env_name: str, num_envs: int, repeats: int) -> dict:
    """The loop with the paper preset's SAC (gSDE, optimistic Adam, linear lr) against the loop
    with BRAX_SOLVER, timed in alternation (compare_configs): what the preset costs, apart from
    the load drift that separates two rows measured one after the other."""
    out, builds = compare_configs(env_name, num_envs, repeats, {"paper": None, "brax_solver": BRAX_SOLVER})
    ratio = out["paper"]["env_steps_per_s"] / out["brax_solver"]["env_steps_per_s"]
    print(f"  paper / brax_solver: {ratio:.2f}")
    path = write_result(f"guitar_loop-solvers-{env_name}", {
        "command": f"python benchmarks/guitar_loop.py --env {env_name} --envs {num_envs} --both-solvers --repeats {repeats}",
        "load_avg_1m_end": os.getloadavg()[0], "paper_over_brax_solver": ratio, **out,
        "times_s": {name: [b["times_s"] for b in bs] for name, bs in builds.items()}})
    print(f"wrote {path}")
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--envs", type=int, nargs="+", default=[1, 16, 64])
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--brax-solver", action="store_true", help="SAC with Brax's settings (Adam, constant lr, no gSDE)")
    p.add_argument("--both-solvers", action="store_true",
                   help="the paper preset's SAC and Brax's settings, timed in alternation at the first --envs")
    args = p.parse_args(argv)
    if args.both_solvers:
        return compare_solvers(args.env, args.envs[0], max(5, args.repeats))
    res = measure(args.env, args.envs, repeats=args.repeats, overrides=BRAX_SOLVER if args.brax_solver else None)
    for r in res["rows"]:
        print(r["num_envs"], r["paper"], r["measured_env_steps_per_s"])


if __name__ == "__main__":
    main()
