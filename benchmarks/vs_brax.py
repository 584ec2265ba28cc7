"""guitar_jax PPO and SAC against Brax's ppo.train and sac.train on our Ant env, same budget.

GPU run (about 50 min on one H100 at the defaults: 3 seeds x {ours, brax} x {ppo 50M, sac 1M}):

    python benchmarks/vs_brax.py --out runs/vs_brax
    python benchmarks/vs_brax.py --out runs/vs_brax --algos ppo --seeds 5

CPU smoke test (a few iterations of all four trainers on the real Ant env, ~3-5 min on 2 cores):

    python benchmarks/vs_brax.py --smoke --out /tmp/vs_brax_smoke

Both sides get the same env (`gj.make_env(env)`, a brax.envs.base.Env, handed to Brax
unchanged), the same hyperparameters where both have them (Brax's Ant PPO values; the paper's
SAC values with Brax's actor-step layout: num_envs envs stepped once, then grad_steps updates),
the same number of env steps and evaluation points, and deterministic evaluation on
`eval_episodes` episodes. Known differences: our PPO's orders of GAE and normaliser (guitar_jax/agents/ppo.py); our SAC
uses SB3's loss conventions (see guitar_jax/agents/sac.py), Brax its own; Adam (not optimistic)
on both sides here, for parity.

Writes <out>/<algo>-<impl>-s<seed>.json (curve of (env_steps, eval return), steady env steps/s,
wall time) and <out>/summary.json (mean final return and env steps/s per algo and impl).
"""

import argparse
import dataclasses
import functools
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from guitar_jax.brax_compat import install_brax_shim


WARMUP_CHUNKS = 2


def steady_chunks(sps: list[float]) -> list[float]:
    """The chunks after the first WARMUP_CHUNKS; with no more chunks than that, the last one."""
    return sps[WARMUP_CHUNKS:] if len(sps) > WARMUP_CHUNKS else sps[-1:]


def steady_rate(sps: list[float]) -> float:
    """Median env steps/s of the chunks after the first WARMUP_CHUNKS, the same rule on both sides.

    The first chunk compiles, and Brax PPO's second compiles its epoch again (its inputs' sharding
    changes after the first under the device_put_replicated shim: 455k against ~920k env steps/s,
    H200, 2026-12-22). A median over all but the first let that chunk into Brax's figure and none
    into ours. The median, not the mean: a burst of load on a shared CPU hits single chunks.
    """
    return float(np.median(steady_chunks(sps))) if sps else float("nan")


@dataclasses.dataclass(frozen=True)
class Budget:
    """Per-algorithm sizes of one comparison."""

    ppo_steps: int = 50_000_000  # env steps of each PPO run
    ppo_envs: int = 4096
    ppo_unroll: int = 5
    ppo_unrolls: int = 16  # Brax: batch_size * num_minibatches / num_envs = 2048 * 32 / 4096
    ppo_minibatches: int = 32
    ppo_epochs: int = 4
    sac_steps: int = 1_000_000  # env steps of each SAC run
    sac_envs: int = 128
    sac_grad_steps: int = 64  # updates after each batched env step (UTD 0.5 at 128 envs)
    sac_batch: int = 256
    sac_learning_starts: int = 8192
    sac_buffer: int = 1_000_000
    num_evals: int = 10  # evaluation points after the initial one
    eval_episodes: int = 128
    hidden: int = 256  # SAC widths (2 layers)
    ppo_policy_hidden: tuple = (32, 32, 32, 32)
    ppo_value_hidden: tuple = (256, 256, 256, 256, 256)


SMOKE = Budget(
    ppo_steps=2 * 8 * 5 * 2 * 4, ppo_envs=8, ppo_unroll=5, ppo_unrolls=2, ppo_minibatches=4, ppo_epochs=2,
    sac_steps=4 * 8 * 4, sac_envs=8, sac_grad_steps=4, sac_batch=32, sac_learning_starts=32, sac_buffer=4096,
    num_evals=2, eval_episodes=4, hidden=32, ppo_policy_hidden=(16, 16), ppo_value_hidden=(16, 16),
)


# --- ours -------------------------------------------------------------------------------------
def chunks_of(total_steps: int, steps_per_call: int, num_evals: int) -> tuple[int, int]:
    """(calls per chunk, chunks) of our host loop: at most num_evals chunks of whole calls, so it
    trains per_chunk * chunks * steps_per_call <= total_steps env steps."""
    calls = max(1, total_steps // steps_per_call)
    per_chunk = max(1, calls // num_evals)
    return per_chunk, min(num_evals, calls // per_chunk)


def ppo_steps_trained(b: "Budget") -> int:
    """The env steps our PPO trains on budget b, which Brax's ppo.train is given as num_timesteps:
    Brax rounds its epochs up (ceil(num_timesteps / (num_evals * one call))) where we round down,
    so at b.ppo_steps = 20M it trained 22.9M to our 19.7M (H100 runs of 2026-12-15 and -21)."""
    per_call = b.ppo_envs * b.ppo_unroll * b.ppo_unrolls
    per_chunk, chunks = chunks_of(b.ppo_steps, per_call, b.num_evals)
    return per_chunk * chunks * per_call


def train_ours(agent, env, total_steps, steps_per_call, budget, seed, episode_length):
    """Host loop: num_evals chunks of jitted lax.scan over agent.step, deterministic evals between."""
    from guitar_jax.evaluate import make_evaluator

    evaluate = make_evaluator(env, agent.network, budget.eval_episodes)
    per_chunk, chunks = chunks_of(total_steps, steps_per_call, budget.num_evals)
    run = jax.jit(lambda s: jax.lax.scan(lambda c, _: agent.step(c), s, None, length=per_chunk), donate_argnums=0)
    key = jax.random.key(seed)
    state = jax.jit(agent.init)(key)
    curve, sps, train_time = [], [], 0.0
    ret = float(evaluate(agent.policy(state), jax.random.fold_in(key, 0))["eval/return"])
    curve.append((0, ret))
    for i in range(1, chunks + 1):
        t0 = time.perf_counter()
        state, _ = run(state)
        jax.block_until_ready(state)
        dt = time.perf_counter() - t0
        train_time += dt
        sps.append(per_chunk * steps_per_call / dt)
        ret = float(evaluate(agent.policy(state), jax.random.fold_in(key, i))["eval/return"])
        curve.append((int(state.env_steps), ret))
        print(f"  ours step {int(state.env_steps):>10d} return {ret:9.1f} sps {sps[-1]:9.0f}", flush=True)
    return {"curve": curve, "final_return": curve[-1][1], "steady_sps": steady_rate(sps),
            "train_walltime_s": train_time, "epoch_sps": sps}


def ours_ppo(env, b: Budget, seed, **overrides):
    """overrides: further PPOConfig fields."""
    from guitar_jax.agents import ppo
    from guitar_jax.envs.wrapper import TrainEnv

    cfg = ppo.PPOConfig(
        unroll_length=b.ppo_unroll, num_unrolls=b.ppo_unrolls, num_minibatches=b.ppo_minibatches,
        num_updates_per_batch=b.ppo_epochs, policy_hidden=b.ppo_policy_hidden, value_hidden=b.ppo_value_hidden,
        **overrides,
    )
    agent = ppo.make(cfg, TrainEnv(env, num_envs=b.ppo_envs))
    per_call = b.ppo_envs * b.ppo_unroll * b.ppo_unrolls
    return train_ours(agent, env, b.ppo_steps, per_call, b, seed, env.episode_length)


def ours_sac(env, b: Budget, seed):
    from guitar_jax.agents import sac
    from guitar_jax.envs.wrapper import TrainEnv

    cfg = sac.SACConfig(
        buffer_size=b.sac_buffer, batch_size=b.sac_batch, train_freq=1, grad_steps=b.sac_grad_steps,
        learning_starts=b.sac_learning_starts, hidden=(b.hidden,) * 2, lr_schedule="constant", optimistic=False,
        total_env_steps=b.sac_steps,
    )
    agent = sac.make(cfg, TrainEnv(env, num_envs=b.sac_envs))
    return train_ours(agent, env, b.sac_steps, b.sac_envs, b, seed, env.episode_length)


# --- brax -------------------------------------------------------------------------------------
def train_brax(train_fn, b: Budget, total_steps, between=None):
    """between: optional callable(i), run after Brax's i-th progress report (i = 0 before its first
    epoch, then after every epoch), outside Brax's timing: benchmarks that time other work in
    alternation with Brax's epochs hook in here."""
    curve, sps, walltime = [], [], 0.0

    def progress(step, metrics):
        nonlocal walltime
        curve.append((int(step), float(metrics["eval/episode_reward"])))
        if "training/sps" in metrics:
            sps.append(float(metrics["training/sps"]))
            walltime = float(metrics.get("training/walltime", walltime))
        print(f"  brax step {int(step):>10d} return {curve[-1][1]:9.1f} sps {sps[-1] if sps else 0:9.0f}", flush=True)
        if between is not None:
            between(len(curve) - 1)

    train_fn(progress_fn=progress, num_timesteps=total_steps, num_evals=b.num_evals + 1,
             num_eval_envs=b.eval_episodes, deterministic_eval=True)
    return {"curve": curve, "final_return": curve[-1][1], "steady_sps": steady_rate(sps), "train_walltime_s": walltime,
            "epoch_sps": sps}


def brax_ppo(env, b: Budget, seed):
    from brax.training.agents.ppo import networks as ppo_networks
    from brax.training.agents.ppo import train as ppo_train

    nets = functools.partial(ppo_networks.make_ppo_networks, policy_hidden_layer_sizes=b.ppo_policy_hidden,
                             value_hidden_layer_sizes=b.ppo_value_hidden)
    fn = functools.partial(
        ppo_train.train, environment=env, episode_length=env.episode_length, num_envs=b.ppo_envs,
        batch_size=b.ppo_envs * b.ppo_unrolls // b.ppo_minibatches, num_minibatches=b.ppo_minibatches,
        unroll_length=b.ppo_unroll, num_updates_per_batch=b.ppo_epochs, discounting=0.97, learning_rate=3e-4,
        entropy_cost=1e-2, reward_scaling=10.0, normalize_observations=True, clipping_epsilon=0.3,
        gae_lambda=0.95, network_factory=nets, seed=seed,
    )
    return train_brax(fn, b, ppo_steps_trained(b))


def brax_sac(env, b: Budget, seed, between=None):
    from brax.training.agents.sac import networks as sac_networks
    from brax.training.agents.sac import train as sac_train

    nets = functools.partial(sac_networks.make_sac_networks, hidden_layer_sizes=(b.hidden,) * 2)
    fn = functools.partial(
        sac_train.train, environment=env, episode_length=env.episode_length, num_envs=b.sac_envs,
        learning_rate=7.3e-4, discounting=0.98, batch_size=b.sac_batch, normalize_observations=True,
        reward_scaling=1.0, tau=0.02, min_replay_size=b.sac_learning_starts, max_replay_size=b.sac_buffer,
        grad_updates_per_step=b.sac_grad_steps, network_factory=nets, seed=seed,
    )
    return train_brax(fn, b, b.sac_steps, between)


def add_ppo_size_args(p):
    """--ppo-envs / --ppo-unrolls: a smaller PPO layout than Brax's Ant one (4096 envs x 16 unrolls),
    e.g. to compare learning on a CPU; batch_size = envs * unrolls / minibatches on Brax's side."""
    p.add_argument("--ppo-envs", type=int, default=None, help="override Budget.ppo_envs")
    p.add_argument("--ppo-unrolls", type=int, default=None, help="override Budget.ppo_unrolls")


def with_ppo_sizes(budget, args):
    sizes = {"ppo_envs": args.ppo_envs, "ppo_unrolls": args.ppo_unrolls}
    return dataclasses.replace(budget, **{k: v for k, v in sizes.items() if v})


RUNNERS = {("ppo", "ours"): ours_ppo, ("ppo", "brax"): brax_ppo, ("sac", "ours"): ours_sac, ("sac", "brax"): brax_sac}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True, help="folder for the JSON results")
    p.add_argument("--env", default="ant", help="guitar_jax env name (Brax-compatible)")
    p.add_argument("--algos", default="ppo,sac", help="comma-separated subset of ppo,sac")
    p.add_argument("--impls", default="ours,brax", help="comma-separated subset of ours,brax")
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--ppo-steps", type=int, default=None, help="override Budget.ppo_steps")
    p.add_argument("--sac-steps", type=int, default=None, help="override Budget.sac_steps")
    add_ppo_size_args(p)
    p.add_argument("--smoke", action="store_true", help="tiny sizes, 1 seed: proves the pipeline end to end on CPU")
    args = p.parse_args(argv)

    install_brax_shim()
    import guitar_jax as gj

    budget = SMOKE if args.smoke else Budget()
    if args.ppo_steps:
        budget = dataclasses.replace(budget, ppo_steps=args.ppo_steps)
    if args.sac_steps:
        budget = dataclasses.replace(budget, sac_steps=args.sac_steps)
    budget = with_ppo_sizes(budget, args)
    seeds = 1 if args.smoke else args.seeds
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gj.make_env(args.env)
    summary = {"env": args.env, "smoke": args.smoke, "budget": dataclasses.asdict(budget),
               "devices": [d.device_kind for d in jax.devices()], "jax": jax.__version__, "results": {}}
    # Seeds outermost and the summary rewritten after every run: a run cut short by a time limit
    # still leaves both implementations compared on the seeds it finished.
    for algo in args.algos.split(","):
        runs = {impl: [] for impl in args.impls.split(",")}
        for seed in range(seeds):
            for impl in runs:
                print(f"{algo} {impl} seed {seed}", flush=True)
                t0 = time.perf_counter()
                res = RUNNERS[(algo, impl)](env, budget, seed)
                res.update(algo=algo, impl=impl, seed=seed, env=args.env, total_walltime_s=time.perf_counter() - t0)
                (out / f"{algo}-{impl}-s{seed}.json").write_text(json.dumps(res, indent=2))
                runs[impl].append(res)
                finals, sps = [r["final_return"] for r in runs[impl]], [r["steady_sps"] for r in runs[impl]]
                summary["results"][f"{algo}/{impl}"] = {
                    "final_return_mean": float(np.mean(finals)), "final_returns": finals,
                    "steady_sps_mean": float(np.mean(sps)), "steady_sps": sps,
                }
                (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary["results"], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
