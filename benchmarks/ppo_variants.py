"""Which of our PPO's departures from Brax's ppo.train changes learning on Ant (a GPU A/B).

benchmarks/vs_brax.py found our PPO behind Brax's at the same budget (H100, 2026-12-15, 20M env
steps: ours 934-1361, Brax 2639-2860). PPOConfig has switches for the differences: Brax's swish
activation, its observation-statistics order (normalize_first), GAE recomputed in every
minibatch of whole unrolls (gae_per_minibatch) and its advantage estimator (advantage="brax"). This trains our PPO on vs_brax.py's budget and
evaluation with each variant, seeds outermost, writing <out>/<variant>-s<seed>.json after every
run (so a run cut by a time limit keeps what finished):

    python benchmarks/ppo_variants.py --out runs/ppo_variants --steps 20000000 --seeds 2
    python benchmarks/ppo_variants.py --out /tmp/pv --smoke        # tiny sizes, CPU
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

BRAX = {"activation": "swish", "normalize_first": True, "gae_per_minibatch": True, "advantage": "brax"}
VARIANTS = {
    "ours": {},
    "swish": {"activation": "swish"},
    "normalize_first": {"normalize_first": True},
    "gae_per_minibatch": {"gae_per_minibatch": True},
    "brax_advantage": {"advantage": "brax"},
    "swish_normalize_first": {"activation": "swish", "normalize_first": True},
    "brax_all": BRAX,
}


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--env", default="ant")
    p.add_argument("--steps", type=int, default=20_000_000)
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    p.add_argument("--smoke", action="store_true")
    args = p.parse_args(argv)

    import guitar_jax as gj

    try:
        from benchmarks.vs_brax import SMOKE, Budget, ours_ppo
    except ImportError:  # run as a script
        from vs_brax import SMOKE, Budget, ours_ppo
    budget = SMOKE if args.smoke else dataclasses.replace(Budget(), ppo_steps=args.steps)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gj.make_env(args.env)
    finals = {}
    for seed in range(args.seeds):
        for name in args.variants:
            print(f"ppo variant {name} {VARIANTS[name]} seed {seed}", flush=True)
            t0 = time.perf_counter()
            res = ours_ppo(env, budget, seed, **VARIANTS[name])
            res.update(variant=name, overrides=VARIANTS[name], seed=seed, env=args.env,
                       total_walltime_s=time.perf_counter() - t0)
            (out / f"{name}-s{seed}.json").write_text(json.dumps(res, indent=2))
            finals.setdefault(name, []).append(res["final_return"])
            print(f"  {name} seed {seed}: final return {res['final_return']:.1f}, steady {res['steady_sps']:,.0f} "
                  f"env steps/s", flush=True)
    print(json.dumps({k: {"finals": v, "mean": float(np.mean(v))} for k, v in finals.items()}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
