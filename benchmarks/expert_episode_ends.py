"""Why a shipped locomotion policy's episodes end before the horizon: a fall or a jump out of range.

    python benchmarks/expert_episode_ends.py ant [--episodes 32] [--sample]

Runs the policy from its env's start distribution (deterministic actions unless --sample) and
prints, for every episode that terminates, the step and the torso height there: below the healthy
range's low end is a fall, above its high end a jump (Brax's Ant ends at z outside (0.2, 1.0)).
2026-12-18, 2-core AMD EPYC, `ant`, 32 episodes (log: benchmarks/results/expert_episode_ends-ant-*):
21 ran the full 1000 steps; of the 11 others, 9 ended by a jump (z 1.00-1.04; two at steps 4 and 6)
and 2 by a fall (z 0.15, 0.18). With --sample: 14 full, 9 jumps, 9 falls.
"""

import argparse

import jax
import jax.numpy as jnp

from guitar_jax.data import load_named_policy
from guitar_jax.envs import make_env


def first_ends(env, act, reset_keys: jax.Array, step_keys: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Episodes from `env.reset(reset_keys[i])`, `len(step_keys)` steps of `act(obs, key) -> action`.

    Returns (first [n] int: the step index of each episode's first termination, -1 where it ran the
    whole horizon; qpos [n, nq] at that step, the last step's for -1). The caller picks the keys,
    so each script keeps its own random streams.
    """
    state = jax.vmap(env.reset)(reset_keys)

    def body(state, k):
        state = jax.vmap(env.step)(state, act(state.obs, k))
        return state, (state.pipeline_state.qpos, state.done)

    qpos, done = jax.lax.scan(body, state, step_keys)[1]  # [H, n, nq], [H, n]
    ended = done.any(axis=0)
    first = jnp.where(ended, jnp.argmax(done > 0, axis=0), -1)
    at = jnp.where(ended, first, done.shape[0] - 1)
    return first, qpos[at, jnp.arange(done.shape[1])]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("name")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--sample", action="store_true", help="sampled actions instead of the mode")
    args = p.parse_args(argv)
    policy = load_named_policy(args.name)
    env, n = make_env(policy.meta.get("env", args.name)), args.episodes

    def act(obs, k):
        if args.sample:
            return policy.network.sample(policy.params, obs, k)[0]
        return policy.network.mode(policy.params, obs)

    @jax.jit
    def run(key):
        k_reset, k_run = jax.random.split(key)
        return first_ends(env, act, jax.random.split(k_reset, n), jax.random.split(k_run, env.episode_length))

    first, qpos = jax.device_get(run(jax.random.key(0)))
    ended = [e for e in range(n) if first[e] >= 0]
    print(f"{args.name}: {n - len(ended)} of {n} episodes ran the full {env.episode_length} steps "
          f"({'sampled' if args.sample else 'deterministic'} actions)")
    for e in ended:
        print(f"  episode {e}: ended at step {int(first[e])} with torso z {qpos[e, 2]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
