"""Re-evaluates shipped policies on this machine: do they solve their task here, not only where trained?

    python -m guitar_jax.experts.check ant humanoid --episodes 32

Prints, per policy, on its own env from the start distribution (deterministic actions, or sampled
ones with --sampled, the mode the maze settings collect with): mean and
std of the return, the random policy's return, the fraction of episodes that last the whole
horizon without terminating, the median length, the forward (x) distance of the root body, and the
success rate (mazes). The policies were trained on a GPU; MJX on a CPU gives slightly different
floats, so a balance task can fall here where it stood there: this shows whether it does.
"""

from __future__ import annotations

import argparse
import json

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.data import load_named_policy
from guitar_jax.envs import make_env
from guitar_jax.evaluate import make_joint_evaluator


def check(name: str, episodes: int = 32, seed: int = 0, deterministic: bool = True) -> dict:
    """Evaluation figures of shipped policy `name` on the env its provenance names."""
    policy = load_named_policy(name)
    env = make_env(policy.meta.get("env", name))
    key = jax.random.key(seed)
    # The policy and the random one side by side, from the same key: one compile, not two.
    ev, rand = jax.device_get(make_joint_evaluator(env, (policy.network, None), episodes, deterministic)(
        (policy.params, None), jnp.stack([key, key])))
    ret, length, dx, success = (np.asarray(ev[f"eval/{k}"]) for k in ("returns", "lengths", "x_distances", "successes"))
    random_return = float(rand["eval/return"])
    return {
        "name": name, "env": env.name, "actions": "mode" if deterministic else "sampled",
        "device": f"{jax.devices()[0].platform}", "episodes": episodes,
        "return_mean": float(ret.mean()), "return_std": float(ret.std()), "random_return": random_return,
        "full_episodes": float(np.mean(length >= env.episode_length)), "median_length": float(np.median(length)),
        "horizon": env.episode_length, "x_distance_mean": float(dx.mean()), "success": float(success.mean()),
        "trained_on": policy.meta.get("device"), "trained_return": policy.meta.get("eval_return"),
    }


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m guitar_jax.experts.check", description=__doc__.split("\n")[0])
    p.add_argument("names", nargs="+", help="shipped policy names (guitar_jax/experts/params/*.msgpack)")
    p.add_argument("--episodes", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--sampled", action="store_true", help="sample actions instead of the policy's mode")
    p.add_argument("--json", action="store_true", help="one JSON object per line instead of a table")
    args = p.parse_args(argv)
    if args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    for name in args.names:
        load_named_policy(name)  # fail on a bad name before any compile
    for name in args.names:
        r = check(name, args.episodes, args.seed, not args.sampled)
        if args.json:
            print(json.dumps(r), flush=True)
        else:
            print(f"{r['name']:22s} return {r['return_mean']:9.1f} +- {r['return_std']:7.1f}  random "
                  f"{r['random_return']:8.1f}  full {r['full_episodes']:5.0%} of {r['episodes']} "
                  f"(median length {r['median_length']:.0f}/{r['horizon']})  x {r['x_distance_mean']:7.2f} m  "
                  f"success {r['success']:.0%}  [{r['actions']} actions, {r['device']}; trained on {r['trained_on']}: "
                  f"{r['trained_return']:.1f}]", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
