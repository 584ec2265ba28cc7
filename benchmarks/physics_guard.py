"""What `MjxEnv.step`'s blow-up guard costs: env steps/s with the guard against the same step without it.

The guard (guitar_jax/envs/core.py, `physics_ok`) checks qpos and qvel after the physics and
selects the previous state wherever they are not finite. Without it is `physics_ok` replaced by a
constant True, which XLA folds away, so the two programs differ only by the check and the select.
Both are a jitted `lax.scan` of vmapped steps with random actions in [-1, 1], timed in alternation
in one process (benchmarks.common.best_times); the ratio is the figure.

    python benchmarks/physics_guard.py [--envs ant humanoid antmaze_time] [--batch 128] [--steps 100]
"""

import argparse
import sys

import jax
import jax.numpy as jnp

import guitar_jax as gj
from guitar_jax.envs import core

try:
    from benchmarks.common import best_times, write_result
except ImportError:  # run as a script
    from common import best_times, write_result


def rollout(env, batch: int, steps: int):
    """A jitted function key -> final states of `steps` vmapped steps from `batch` resets."""
    def run(key):
        states = jax.vmap(env.reset)(jax.random.split(key, batch))

        def body(s, k):
            a = jax.random.uniform(k, (batch, env.action_size), minval=-1.0, maxval=1.0)
            return jax.vmap(env.step)(s, a), None

        states, _ = jax.lax.scan(body, states, jax.random.split(key, steps))
        return states.obs
    return jax.jit(run)


def measure(name: str, batch: int, steps: int, rounds: int) -> dict:
    guarded = rollout(gj.make_env(name), batch, steps)
    original = core.physics_ok
    core.physics_ok = lambda data: jnp.ones((), bool)
    try:
        unguarded = rollout(gj.make_env(name), batch, steps)
        jax.block_until_ready(unguarded(jax.random.key(0)))  # traced while the guard is off
    finally:
        core.physics_ok = original
    key = jax.random.key(1)
    best = best_times({"guarded": lambda: guarded(key), "unguarded": lambda: unguarded(key)}, rounds=rounds)
    rates = {k: batch * steps / v for k, v in best.items()}
    row = {"env": name, "batch": batch, "steps": steps, "rounds": rounds, "guarded_steps_per_s": rates["guarded"],
           "unguarded_steps_per_s": rates["unguarded"], "guarded_over_unguarded": rates["guarded"] / rates["unguarded"]}
    print(f"{name}: {rates['guarded']:,.0f} env steps/s guarded, {rates['unguarded']:,.0f} without the guard "
          f"({row['guarded_over_unguarded']:.3f}x)", flush=True)
    return row


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", nargs="+", default=["ant", "humanoid", "antmaze_time"])
    p.add_argument("--batch", type=int, default=128)
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--rounds", type=int, default=5)
    args = p.parse_args(argv)
    rows = [measure(n, args.batch, args.steps, args.rounds) for n in args.envs]
    path = write_result("physics-guard", {"rows": rows})
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
