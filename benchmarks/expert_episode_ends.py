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
import numpy as np

from guitar_jax.data import load_named_policy
from guitar_jax.envs import make_env


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("name")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--sample", action="store_true", help="sampled actions instead of the mode")
    args = p.parse_args(argv)
    policy = load_named_policy(args.name)
    env, n = make_env(policy.meta.get("env", args.name)), args.episodes

    @jax.jit
    def run(key):
        k_reset, k_run = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(k_reset, n))

        def body(state, k):
            if args.sample:
                action = policy.network.sample(policy.params, state.obs, k)[0]
            else:
                action = policy.network.mode(policy.params, state.obs)
            state = jax.vmap(env.step)(state, action)
            return state, (state.pipeline_state.qpos[:, 2], state.done)

        return jax.lax.scan(body, state, jax.random.split(k_run, env.episode_length))[1]

    z, done = jax.device_get(run(jax.random.key(0)))
    ended = [e for e in range(n) if done[:, e].any()]
    print(f"{args.name}: {n - len(ended)} of {n} episodes ran the full {env.episode_length} steps "
          f"({'sampled' if args.sample else 'deterministic'} actions)")
    for e in ended:
        t = int(np.argmax(done[:, e]))
        print(f"  episode {e}: ended at step {t} with torso z {z[t, e]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
