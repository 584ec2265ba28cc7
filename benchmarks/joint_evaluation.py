"""The run's reference returns: four policies one at a time (a program per network shape) against
side by side in one env batch (`make_joint_evaluator`, one program), seconds with the compile.

    python benchmarks/joint_evaluation.py [--env humanoid_long_thigh] [--episodes N] [--out FILE.json]

The policies are those `reference_returns` evaluates for the env's GUITAR setting (random, expert,
pi*, and a random-init network of the BC fit's shape, so that no BC training is timed). Both ways
run in this one process with JAX's persistent compilation cache off, one at a time first (one
program per network shape, as make_evaluator's memo gives: expert and pi* share one); the two ways
share no jitted function, so the second gains only Python-side trace caches of the env's jitted
physics, which both use.
"""

import argparse
import os
import time

os.environ.setdefault("JAX_ENABLE_COMPILATION_CACHE", "false")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import guitar_jax as gj  # noqa: E402
from guitar_jax.policy import PolicyNetwork  # noqa: E402
from guitar_jax.config import load_config  # noqa: E402
from guitar_jax.evaluate import make_evaluator, make_joint_evaluator  # noqa: E402
from guitar_jax.experiment import reference_policies  # noqa: E402

try:
    from benchmarks.common import emit_row  # noqa: E402
except ImportError:  # run as a script: python benchmarks/joint_evaluation.py
    from common import emit_row  # noqa: E402


def policies(cfg, env):
    out = [("random", None, None)] + [(name, net, params) for _, name, net, params in reference_policies(cfg, env)]
    bc = PolicyNetwork(env.observation_size, env.action_size, tuple(cfg.bc.hidden))
    out.append(("bc-shaped", bc, bc.init(jax.random.key(0))))
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="humanoid_long_thigh")
    p.add_argument("--episodes", type=int, default=None, help="episodes per policy (default: the cpu preset's)")
    p.add_argument("--out", default=None)
    a = p.parse_args()
    cfg = load_config("guitar", a.env, "cpu")
    episodes = a.episodes or cfg.eval_episodes
    env = gj.make_env(a.env)
    pols = policies(cfg, env)
    keys = jax.random.split(jax.random.key(0), len(pols))

    t = time.perf_counter()
    # make_evaluator's memo gives one program per network shape (expert and pi* share one).
    alone = [jax.device_get(make_evaluator(env, net, episodes)(params, k)) for (_, net, params), k in zip(pols, keys)]
    one_at_a_time = time.perf_counter() - t

    t = time.perf_counter()
    joint = jax.device_get(make_joint_evaluator(env, tuple(n for _, n, _ in pols), episodes)(
        tuple(q for _, _, q in pols), jnp.stack(list(keys))))
    side_by_side = time.perf_counter() - t

    row = {"env": a.env, "episodes_per_policy": episodes, "policies": [n for n, _, _ in pols],
           "one_at_a_time_s": one_at_a_time, "side_by_side_s": side_by_side,
           "ratio": one_at_a_time / side_by_side,
           "returns_one_at_a_time": [float(r["eval/return"]) for r in alone],
           "returns_side_by_side": [float(r["eval/return"]) for r in joint]}
    emit_row(row, a.out)


if __name__ == "__main__":
    main()
