"""`python -m guitar_jax.envs list | show NAME | export NAME [--out FILE]`."""

import argparse
import sys

import numpy as np

from guitar_jax.envs.build import DERIVED_FIELDS, build_mjspec, build_model, fingerprint, model_diff
from guitar_jax.envs.spec import SpecError, load_spec, spec_names


def _fmt(value) -> str:
    if isinstance(value, np.ndarray):
        return np.array2string(np.round(value, 4), threshold=12, separator=", ").replace("\n", "")
    return str(value)


def cmd_list() -> None:
    for name in spec_names():
        spec = load_spec(name)
        print(f"{name:24s} {spec.task:9s} H={spec.episode_length:<5d} {spec.description}")


def cmd_show(name: str) -> None:
    spec = load_spec(name)
    base, variant = build_model(spec, with_edits=False), build_model(spec)
    print(f"{name}: {spec.description}")
    print(f"  file: {spec.path}\n  base model: {spec.model} (root spec '{spec.root}')")
    print(f"  task: {spec.task}, episode length {spec.episode_length}, {spec.substeps} substeps "
          f"of {variant.opt.timestep} s, fingerprint {fingerprint(variant)}")
    if spec.maze:
        print("  maze map:\n" + "\n".join("    " + row for row in spec.maze.map))
    diff = model_diff(base, variant)
    derived = sorted(f for f in diff if f in DERIVED_FIELDS)
    print(f"  fields that differ from the base model ({len(diff)}):" if diff else "  identical to the base model")
    for field, (a, b) in sorted(diff.items()):
        if field in DERIVED_FIELDS and isinstance(b, np.ndarray) and a.shape == b.shape:
            continue
        if isinstance(b, np.ndarray) and a.shape == b.shape:
            rows = np.unique(np.nonzero(a != b)[0])
            print(f"    {field} rows {rows.tolist()}:")
            for r in rows[:16]:
                print(f"      [{r}] {_fmt(a[r])} -> {_fmt(b[r])}")
        else:
            print(f"    {field}: {_fmt(a)} -> {_fmt(b)}")


    if derived:
        print("  derived by the compiler from those edits (mass, inertia, bounds, invweights):")
        for field in derived:
            a, b = diff[field]
            rows = np.unique(np.nonzero(a != b)[0]).tolist() if a.shape == b.shape else f"{a} -> {b}"
            print(f"    {field}: {rows}")


def cmd_export(name: str, out: str | None) -> None:
    xml = build_mjspec(load_spec(name)).to_xml()
    path = out or f"{name}.xml"
    with open(path, "w") as f:
        f.write(xml)
    print(f"wrote {path}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m guitar_jax.envs", description=__doc__)
    sub = parser.add_subparsers(dest="cmd", required=True)
    sub.add_parser("list", help="list the registered variants")
    show = sub.add_parser("show", help="show every model field that differs from the base model")
    show.add_argument("name")
    export = sub.add_parser("export", help="write the compiled MJCF of a variant")
    export.add_argument("name")
    export.add_argument("--out", help="output file (default NAME.xml)")
    args = parser.parse_args(argv)
    try:
        if args.cmd == "list":
            cmd_list()
        elif args.cmd == "show":
            cmd_show(args.name)
        else:
            cmd_export(args.name, args.out)
    except SpecError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
