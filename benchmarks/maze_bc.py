"""What the maze BC baseline (TD3+BC with the Q term zeroed, `td3bc.behaviour_clone_seeds`) costs
with and without training the critics its actor never reads.

The paper's maze BC is "the TD3+BC optimizer for 500,000 steps while zeroing out the component of
the actor update that depends on rewards": the actor's loss is the BC term alone, so the critics
TD3+BC would train beside it change nothing that is returned. This script times, in one process,
one pretraining chunk of several seeds in one vmapped program (the --algo bc / bc_mix path) both
ways, in alternation (`benchmarks.common.best_times`), on synthetic data of the mazes' sizes (obs
31, action 8, 100k rows), and checks the actors agree.

    python benchmarks/maze_bc.py [--seeds 5] [--rounds 3]
"""

import argparse

import jax
import jax.numpy as jnp

from guitar_jax.agents import td3bc
from guitar_jax.config import load_config
from guitar_jax.types import Transition

try:
    from benchmarks.common import best_times, write_result
except ImportError:  # run as a script
    from common import best_times, write_result


def synthetic(n: int, obs: int, act: int) -> Transition:
    k = jax.random.split(jax.random.key(0), 3)
    o = jax.random.normal(k[0], (n, obs))
    a = jnp.tanh(jax.random.normal(k[1], (n, act)))
    return Transition(obs=o, action=a, reward=jax.random.normal(k[2], (n,)), discount=jnp.ones((n,)),
                      next_obs=o + 0.01, truncation=jnp.zeros((n,)))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--rounds", type=int, default=3, help=f"alternating rounds of one {td3bc.BC_CHUNK}-step chunk each")
    p.add_argument("--rows", type=int, default=100_000)
    args = p.parse_args()
    cfg = load_config("bc", "antmaze_time", "paper").td3bc
    data = synthetic(args.rows, 31, 8)
    steps = td3bc.BC_CHUNK
    learning = td3bc._bc_learning(cfg, data, steps)
    keys = jax.random.split(jax.random.key(1), args.seeds)
    out = {"seeds": args.seeds, "steps_per_chunk": steps, "rounds": args.rounds, "rows": args.rows,
           "hidden": list(cfg.hidden), "batch_size": cfg.batch_size}
    learners = jax.jit(jax.vmap(learning.init))(keys)
    fns = {}
    for name, critics in (("with_critics", True), ("actor_only", False)):
        chunk = jax.jit(jax.vmap(lambda l, k, c=critics: learning.pretrain(l, data, None, k, steps, train_critics=c)))
        fns[name] = lambda chunk=chunk: chunk(learners, keys)
    # One chunk each from the same learners, the two timed in alternation (load hits both alike).
    best = best_times(fns, rounds=args.rounds)
    actors = {name: fn()[0].policy for name, fn in fns.items()}
    for name, seconds in best.items():
        out[name] = {"s_per_step_min": seconds / steps}
        print(f"{name}: {seconds / steps * 1e3:.3f} ms per step of {args.seeds} seeds; 500k steps = "
              f"{seconds / steps * 5e5 / 60:.1f} min", flush=True)
    out["speedup"] = out["with_critics"]["s_per_step_min"] / out["actor_only"]["s_per_step_min"]
    diff = max(float(jnp.max(jnp.abs(x - y))) for x, y in
               zip(jax.tree.leaves(actors["with_critics"]), jax.tree.leaves(actors["actor_only"])))
    out["actor_max_abs_diff"] = diff
    print(f"actor only is {out['speedup']:.2f}x faster; the actors differ by at most {diff:.2e}")
    print(write_result("maze_bc", out))


if __name__ == "__main__":
    main()
