"""How many episodes the run's reference returns need: the spread of each reference policy's
episode returns, and the seconds `reference_returns` takes (compile and BC fit included) per count.

    python benchmarks/reference_episodes.py [--env humanoid_long_thigh] [--episodes 4 32] [--out FILE.json]

Each count runs `experiment.reference_returns` of the cpu-preset GUITAR config in a fresh
subprocess with JAX's persistent compilation cache off, as a run's first call pays it; then the
parent evaluates random, expert and pi* side by side at the largest count and reports each one's
mean, standard deviation and the standard error a count of n episodes gives (s.d. / sqrt(n)).
"""

import argparse
import json
import os
import subprocess
import sys

os.environ.setdefault("JAX_ENABLE_COMPILATION_CACHE", "false")

CHILD = """
import json, sys, time
import jax
from guitar_jax.config import load_config
from guitar_jax.experiment import reference_returns, setup
cfg = load_config("guitar", sys.argv[1], "cpu", {"reference_episodes": sys.argv[2]})
exp = setup(cfg, jax.random.key(0))
t = time.perf_counter()
refs = reference_returns(exp, jax.random.key(0))
print(json.dumps({"seconds": time.perf_counter() - t, "references": refs}))
"""


def timed_references(env: str, episodes: int) -> dict:
    out = subprocess.run([sys.executable, "-c", CHILD, env, str(episodes)], check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def spread(env_name: str, episodes: int) -> dict:
    import jax
    import numpy as np

    import guitar_jax as gj
    from guitar_jax.config import load_config
    from guitar_jax.evaluate import make_joint_evaluator
    from guitar_jax.experiment import reference_policies

    cfg = load_config("guitar", env_name, "cpu")
    env = gj.make_env(env_name)
    named = [("random", None, None)] + [(label, net, params) for label, _, net, params in reference_policies(cfg, env)]
    evaluate = make_joint_evaluator(env, tuple(n for _, n, _ in named), episodes)
    figures = jax.device_get(evaluate(tuple(q for _, _, q in named), jax.random.split(jax.random.key(1), len(named))))
    out = {}
    for (label, _, _), f in zip(named, figures):
        r = np.asarray(f["eval/returns"], np.float64)
        out[label] = {"mean": float(r.mean()), "std": float(r.std(ddof=1)), "returns": [round(float(x), 1) for x in r],
                      "mean_length": float(np.mean(f["eval/lengths"]))}
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="humanoid_long_thigh")
    p.add_argument("--episodes", type=int, nargs="+", default=[4, 32])
    p.add_argument("--out", default=None)
    a = p.parse_args()
    timings = {n: timed_references(a.env, n) for n in a.episodes}
    per_policy = spread(a.env, max(a.episodes))
    for fig in per_policy.values():
        fig["standard_error"] = {n: fig["std"] / n ** 0.5 for n in a.episodes}
    try:
        from benchmarks.common import emit_row
    except ImportError:  # run as a script: python benchmarks/reference_episodes.py
        from common import emit_row
    emit_row({"env": a.env, "reference_returns": timings, f"spread_over_{max(a.episodes)}_episodes": per_policy}, a.out)


if __name__ == "__main__":
    main()
