"""Which of our PPO's departures from Brax's ppo.train changes learning (an A/B, CPU or GPU).

benchmarks/vs_brax.py found our PPO behind Brax's at the same budget (H100, 2026-12-15, 20M env
steps on Ant: ours 934-1361, Brax 2639-2860). PPOConfig has switches for the differences: the
activation (ReLU until 2026-12-17, swish as Brax's since), its observation-statistics order
(normalize_first), GAE recomputed in every minibatch of whole unrolls (gae_per_minibatch) and
its advantage estimator (advantage="brax"). This trains our PPO on vs_brax.py's budget and
evaluation with each variant (and with --brax Brax's ppo.train), seeds outermost, writing
<out>/<variant>-s<seed>.json after every run (so a run cut by a time limit keeps what finished).
On CPU (2026-12-17, 256 envs) the gap reproduced on pointmass and the activation alone closed it
(curve means, 2 seeds: ReLU -40, swish -10, Brax -13; the three orders -20 to -40), and on Ant
swish learnt faster than ReLU over 1M steps (697 vs 506; final 1203 / 726 vs 384 / 409):
benchmarks/results/ppo_variants-cpu2-AMD-EPYC-2026-12-17-summary.txt. On an H200 (2026-12-21,
Ant, 20M steps, 3 seeds) the three orders together learnt as Brax does: finals 3,113 / 1,995 /
3,014 against 1,836 / 1,898 / 1,147 with the textbook orders (curve means 1,434 vs 671), so they
are our defaults since (benchmarks/results/ppo_variants-ant-gpu-h200-2026-12-21*, where "ours" is
today's "textbook"); which of the three carries it was not run.

    python benchmarks/ppo_variants.py --out runs/ppo_variants --steps 20000000 --seeds 2
    python benchmarks/ppo_variants.py --out /tmp/pv --smoke        # tiny sizes, CPU
    python benchmarks/ppo_variants.py --env pointmass --steps 1000000 --ppo-envs 256 --ppo-unrolls 8 \
        --seeds 2 --brax --out /tmp/pv        # the CPU A/B (2 cores, ~20 min), Brax's ppo.train beside
    python benchmarks/ppo_variants.py --out /tmp/pv --summarise   # the table of a finished run
"""

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

BRAX = {"activation": "swish", "normalize_first": True, "gae_per_minibatch": True, "advantage": "brax"}
TEXTBOOK = {"normalize_first": False, "gae_per_minibatch": False, "advantage": "gae"}
# Since 2026-12-21 our defaults are Brax's orders ("ours" = "brax_all"); the single-switch variants
# start from the textbook orders (our defaults until then), as the records made before did.
VARIANTS = {
    "ours": {},
    "textbook": TEXTBOOK,  # the default before 2026-12-21 (the H200 A/B of that day: ppo.py's docstring)
    "relu": {**TEXTBOOK, "activation": "relu"},  # the default before 2026-12-17
    "swish": TEXTBOOK,
    "normalize_first": {**TEXTBOOK, "normalize_first": True},
    "gae_per_minibatch": {**TEXTBOOK, "gae_per_minibatch": True},
    "brax_advantage": {**TEXTBOOK, "advantage": "brax"},
    "swish_normalize_first": {**TEXTBOOK, "normalize_first": True},
    "brax_all": BRAX,
}
# Without "swish", "swish_normalize_first" and "brax_all": the same runs as "textbook",
# "normalize_first" and "ours" (kept by name for the records made before).
DEFAULT_VARIANTS = ["ours", "textbook", "normalize_first", "gae_per_minibatch", "brax_advantage"]

def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", required=True)
    p.add_argument("--env", default="ant")
    p.add_argument("--steps", type=int, default=20_000_000)
    p.add_argument("--seeds", type=int, default=1)
    p.add_argument("--variants", nargs="+", default=DEFAULT_VARIANTS, choices=list(VARIANTS))
    p.add_argument("--smoke", action="store_true")
    p.add_argument("--brax", action="store_true", help="also Brax's ppo.train on the same budget, each seed")
    p.add_argument("--summarise", action="store_true", help="only print the table of the JSONs already in --out")
    try:
        from benchmarks.vs_brax import SMOKE, Budget, add_ppo_size_args, brax_ppo, ours_ppo, with_ppo_sizes
    except ImportError:  # run as a script
        from vs_brax import SMOKE, Budget, add_ppo_size_args, brax_ppo, ours_ppo, with_ppo_sizes
    add_ppo_size_args(p)
    args = p.parse_args(argv)
    if args.summarise:
        summarise(Path(args.out))
        return 0

    import guitar_jax as gj
    from guitar_jax.brax_compat import install_brax_shim

    install_brax_shim()
    budget = SMOKE if args.smoke else with_ppo_sizes(dataclasses.replace(Budget(), ppo_steps=args.steps), args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    env = gj.make_env(args.env)
    finals = {}
    runs = [("brax", None)] * args.brax + [(name, VARIANTS[name]) for name in args.variants]
    for seed in range(args.seeds):
        for name, overrides in runs:
            print(f"ppo variant {name} {overrides} seed {seed}", flush=True)
            t0 = time.perf_counter()
            res = brax_ppo(env, budget, seed) if overrides is None else ours_ppo(env, budget, seed, **overrides)
            res.update(variant=name, overrides=overrides, seed=seed, env=args.env, budget=dataclasses.asdict(budget),
                       total_walltime_s=time.perf_counter() - t0)
            (out / f"{name}-s{seed}.json").write_text(json.dumps(res, indent=2))
            finals.setdefault(name, []).append(res["final_return"])
            print(f"  {name} seed {seed}: final return {res['final_return']:.1f}, steady {res['steady_sps']:,.0f} "
                  f"env steps/s", flush=True)
    print(json.dumps({k: {"finals": v, "mean": float(np.mean(v))} for k, v in finals.items()}, indent=2))
    summarise(out)
    return 0


def summarise(folder: Path) -> None:
    """Per variant and seed: the mean eval return over the curve after step 0 (learning speed, less
    noisy than the last point), the mean over its first 30% of steps, and the final return."""
    rows = {}
    for path in sorted(Path(folder).glob("*-s*.json")):
        r = json.loads(path.read_text())
        curve = [(s, ret) for s, ret in r["curve"] if s > 0]
        horizon = max(s for s, _ in curve)
        early = [ret for s, ret in curve if s <= 0.3 * horizon]
        rows.setdefault(r["variant"], []).append((r["seed"], np.mean([ret for _, ret in curve]), np.mean(early),
                                                  r["final_return"]))
    print(f"\n{'variant':18s} {'curve mean (seeds)':>26s} {'first 30%':>20s} {'final':>20s}")
    for name, rs in rows.items():
        col = lambda i: " ".join(f"{x[i]:8.1f}" for x in rs)
        print(f"{name:18s} {col(1):>26s} {col(2):>20s} {col(3):>20s}   mean of curve means {np.mean([x[1] for x in rs]):8.1f}")


if __name__ == "__main__":
    raise SystemExit(main())
