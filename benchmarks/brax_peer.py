"""The JAX peer: Brax's own sac.train and ppo.train (plain RL) against ours on our Ant env, env steps/s.

Both sides run benchmarks/vs_brax.py's trainers (the same env object, `gj.make_env(env)`, handed
to Brax unchanged; the same sizes where both have them), at the same env count and
update-to-data ratio: SAC steps all N envs once and then takes N gradient steps (UTD 1, Brax's
actor-step layout, `grad_updates_per_step = N`); PPO uses the same rollout and minibatch sizes
(Brax batch_size = N * num_unrolls / num_minibatches). Throughput is steady-state: each side
trains over `chunks` (7) equal timed chunks and reports the median of all but the first two
(`vs_brax.steady_rate`: the first compiles, and Brax PPO's second compiles its training epoch a
second time, its inputs' sharding changing after the first epoch under the device_put_replicated
shim); Brax's figures are its own `training/sps` per epoch, ours the env steps of a chunk over its
time. Evaluations (one episode) run between chunks, untimed.

    python benchmarks/brax_peer.py [--algos sac ppo]
"""

import argparse
import dataclasses

try:
    from benchmarks import vs_brax
except ImportError:  # run as a script
    import vs_brax


@dataclasses.dataclass(frozen=True)
class PeerSizes:
    sac_envs: int = 16
    # timed chunks (= evaluations after the first) of each trainer; median of all but the first two.
    # 7: row 5 pairs the GUITAR loop's rounds with Brax SAC's epochs 2-7 (6 pairs).
    chunks: int = 7
    # One chunk: this many actor steps of all envs. 32 x 16 envs is ~3 s on 2 cores: 8 (~0.7 s)
    # left each side's median swinging 118-216 env steps/s within one run (2026-12-15).
    sac_chunk_calls: int = 32
    sac_learning_starts: int = 64  # must fit in the first (untimed) chunk
    sac_buffer: int = 100_000
    ppo_envs: int = 64  # configs/presets/cpu.toml's PPO layout
    ppo_unroll: int = 10
    ppo_unrolls: int = 4
    ppo_minibatches: int = 8
    ppo_epochs: int = 4
    ppo_chunk_calls: int = 4
    eval_episodes: int = 1


def budget(s: PeerSizes) -> "vs_brax.Budget":
    """A vs_brax.Budget with `s.chunks` timed chunks per trainer (num_evals) and SAC at UTD 1."""
    sac_steps = s.sac_learning_starts + s.chunks * s.sac_chunk_calls * s.sac_envs
    ppo_call = s.ppo_envs * s.ppo_unroll * s.ppo_unrolls
    first_chunk = sac_steps // s.sac_envs // s.chunks * s.sac_envs
    if s.sac_learning_starts > first_chunk:
        raise ValueError(f"sac_learning_starts={s.sac_learning_starts} must fit in the first chunk ({first_chunk} env "
                         "steps), or a timed chunk would skip gradient steps")
    return vs_brax.Budget(
        ppo_steps=s.chunks * s.ppo_chunk_calls * ppo_call, ppo_envs=s.ppo_envs, ppo_unroll=s.ppo_unroll,
        ppo_unrolls=s.ppo_unrolls, ppo_minibatches=s.ppo_minibatches, ppo_epochs=s.ppo_epochs,
        sac_steps=sac_steps, sac_envs=s.sac_envs, sac_grad_steps=s.sac_envs, sac_batch=256,
        sac_learning_starts=s.sac_learning_starts, sac_buffer=s.sac_buffer, num_evals=s.chunks,
        eval_episodes=s.eval_episodes,
    )


def measure(env_name: str, sizes: PeerSizes, algos=("sac", "ppo"), seed: int = 0, between_brax_sac=None) -> dict:
    """between_brax_sac: callable(i) run after each of Brax SAC's progress reports, untimed by it
    (vs_brax.train_brax): the GUITAR loop's rounds of row 5 run there, in alternation with Brax's epochs."""
    vs_brax.install_brax_shim()
    import guitar_jax as gj

    env = gj.make_env(env_name)
    b = budget(sizes)
    out = {"env": env_name, "budget": dataclasses.asdict(b)}
    for algo in algos:
        res = {}
        for impl in ("ours", "brax"):
            print(f"  {algo} {impl} on {env_name}", flush=True)
            extra = {"between": between_brax_sac} if (algo, impl) == ("sac", "brax") and between_brax_sac else {}
            r = vs_brax.RUNNERS[(algo, impl)](env, b, seed, **extra)
            res[impl] = {"steady_env_steps_per_s": r["steady_sps"], "train_walltime_s": r["train_walltime_s"],
                         "curve": r["curve"], "epoch_sps": r.get("epoch_sps")}
        if algo == "sac":
            res["num_envs"], res["grad_steps_per_actor_step"] = b.sac_envs, b.sac_grad_steps
            res["utd"] = b.sac_grad_steps / b.sac_envs
        else:
            batch = b.ppo_envs * b.ppo_unroll * b.ppo_unrolls
            res["num_envs"], res["batch"], res["minibatch"] = b.ppo_envs, batch, batch // b.ppo_minibatches
            res["updates_per_batch"] = b.ppo_epochs * b.ppo_minibatches
        res["ours_over_brax"] = res["ours"]["steady_env_steps_per_s"] / res["brax"]["steady_env_steps_per_s"]
        out[algo] = res
    return out


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--env", default="ant")
    p.add_argument("--algos", nargs="+", default=["sac", "ppo"])
    args = p.parse_args(argv)
    res = measure(args.env, PeerSizes(), args.algos)
    for algo in args.algos:
        r = res[algo]
        print(algo, r["ours"]["steady_env_steps_per_s"], r["brax"]["steady_env_steps_per_s"], r["ours_over_brax"])


if __name__ == "__main__":
    main()
