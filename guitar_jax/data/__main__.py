"""Command line of the dataset tools.

    python -m guitar_jax.data collect --policy NAME_OR_PATH --env NAME --n 100000 --tremble P --out FILE
                                      [--seed S] [--num-envs B] [--max-t T] [--stochastic]
    python -m guitar_jax.data info FILE
    python -m guitar_jax.data settings
    python -m guitar_jax.data get SETTING [SETTING ...] [--cache DIR] [--regenerate]   (or: get all)
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

from guitar_jax.data.collection import collect, load_named_policy
from guitar_jax.data.format import Dataset
from guitar_jax.data.settings import SETTINGS, get_dataset
from guitar_jax.envs import make_env


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m guitar_jax.data", description=__doc__.split("\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)

    c = sub.add_parser("collect", help="roll a policy with tremble and write a dataset file")
    c.add_argument("--policy", required=True,
                   help="a shipped expert name (guitar_jax/experts/params/<NAME>.msgpack), a .msgpack path, or 'random'")
    c.add_argument("--env", required=True, help="registered env name, e.g. ant, humanoid_long_thigh, antmaze_block")
    c.add_argument("--n", type=int, required=True, help="minimum number of transitions (whole episodes are kept)")
    c.add_argument("--tremble", type=float, default=0.0, help="probability of replacing an action by a uniform one")
    c.add_argument("--out", required=True, help="output .npz file")
    c.add_argument("--seed", type=int, default=0, help="PRNG seed (same seed, same data)")
    c.add_argument("--num-envs", type=int, default=64, help="envs stepped in parallel")
    c.add_argument("--max-t", type=int, default=None, help="cut each episode after T steps (time-constraint maze)")
    c.add_argument("--stochastic", action="store_true", help="sample actions instead of the deterministic mode")

    i = sub.add_parser("info", help="print the metadata and a summary of a dataset file")
    i.add_argument("file")

    sub.add_parser("settings", help="list the paper's dataset settings")

    g = sub.add_parser("get", help="generate (or load from cache) paper settings' datasets")
    g.add_argument("setting", nargs="+", help="setting names (see `settings`), or 'all'")
    g.add_argument("--cache", default=None, help="cache root (default: GUITAR_JAX_CACHE or ~/.cache/guitar_jax)")
    g.add_argument("--regenerate", action="store_true", help="collect again even if cached")
    return parser


def _print_info(ds, path=None) -> None:
    out = {"file": str(path) if path else None, "meta": dataclasses.asdict(ds.meta), "summary": ds.summary()}
    print(json.dumps(out, indent=2, default=str))


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "collect":
            policy = load_named_policy(args.policy)
            env = make_env(args.env)
            start = time.time()
            ds = collect(env, policy, args.n, args.tremble, args.seed, num_envs=args.num_envs, max_t=args.max_t,
                         deterministic=not args.stochastic)
            path = ds.save(args.out)
            print(f"wrote {len(ds)} transitions in {ds.num_episodes} episodes to {path} ({time.time() - start:.1f} s)")
            _print_info(ds, path)
        elif args.command == "info":
            _print_info(Dataset.load(args.file), args.file)
        elif args.command == "settings":
            for s in SETTINGS.values():
                extras = "".join(
                    f" {k}={v}" for k, v in (("take", s.take), ("max_t", s.max_t)) if v is not None
                )
                print(f"{s.name:30s} {s.role:8s} env={s.env} policy={s.policy} n={s.n} tremble={s.tremble}{extras}")
        elif args.command == "get":
            names = list(SETTINGS) if args.setting == ["all"] else args.setting
            for name in names:
                start = time.time()
                ds = get_dataset(name, cache_root=args.cache, regenerate=args.regenerate)
                print(f"{name}: {len(ds)} transitions ({time.time() - start:.1f} s)")
                _print_info(ds)
    except (FileNotFoundError, ValueError) as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
