"""Seed spread of the GUITAR pointmass learning test's config: six seeds vmapped in one process.

    python benchmarks/seed_spread.py                                  # the test's config, 200k env steps
    python benchmarks/seed_spread.py '{"disc.lr": 4e-3}' 400000       # overrides (--set keys), steps

Per seed: final deterministic return (32 episodes, the test's evaluation key), the mean over
episodes of the largest and the last distance of the point from the origin (a learner that runs
away shows here), and every 4th outer iteration's disc/loss, expert_f and learner_f. Not a timing
benchmark: it measures whether tests/test_irl.py's threshold (-56.7) holds beyond seed 0. Figures
of 2026-12-14: with f seeing the absolute position, 3 of 6 seeds passed (two ran away, max|q| 21-25);
with the pointmass default since then (f on velocity and goal offset, configs/envs.toml) all 6 pass:
-19.2, -22.0, -28.4, -22.4, -27.4, -54.5, max|q| <= 0.92 (186 s on the 2-core Xeon).
"""

import json
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

import guitar_jax as gj
from guitar_jax.data import get_dataset
from guitar_jax.evaluate import make_evaluator


def main(argv):
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # the test's own config
    from test_irl import small_config

    extra = json.loads(argv[0]) if argv else {}
    steps = int(argv[1]) if len(argv) > 1 else 200_000
    expert, offline = get_dataset("pointmass_expert"), get_dataset("pointmass_offline")
    env = gj.make_env("pointmass")
    algo = gj.irl.make(small_config("guitar", steps=steps, **extra), env, expert, gj.resets.from_dataset(offline, env))
    keys = jax.random.split(jax.random.key(0), 6)
    keys = jnp.concatenate([jax.random.key(0)[None], keys[1:]])  # seed 0 is the test's own key
    t = time.time()
    run = jax.jit(jax.vmap(lambda k: jax.lax.scan(lambda c, _: algo.step(c), algo.init(k), None, length=algo.iterations)))
    states, metrics = run(keys)
    net = algo.network

    evaluate = make_evaluator(env, net, 32)  # the test's evaluator: same episodes for key 1

    @jax.jit
    def distances(params, key):
        """Mean over the evaluator's episodes of the largest and the last |q| (runaways show here)."""
        s = jax.vmap(env.reset)(jax.random.split(jax.random.split(key)[0], 32))

        def body(s, _):
            s = jax.vmap(env.step)(s, net.mode(params, s.obs))
            return s, jnp.linalg.norm(s.pipeline_state.qpos, axis=-1)

        _, dist = jax.lax.scan(body, s, None, length=env.episode_length)
        return dist.max(0).mean(), dist[-1].mean()

    for i in range(keys.shape[0]):
        params = algo.policy(jax.tree.map(lambda x: x[i], states))
        ret = evaluate(params, jax.random.key(1))["eval/return"]
        dmax, dend = distances(params, jax.random.key(1))
        trace = {k: np.round(np.asarray(metrics[f"disc/{k}"][i, ::4]), 2) for k in ("loss", "expert_f", "learner_f")}
        print(f"seed {i}: return {float(ret):8.1f}  max|q| {float(dmax):6.2f}  end|q| {float(dend):6.2f}  {trace}")
    print(f"{extra} {steps} env steps: {time.time() - t:.0f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
