"""What XLA makes of one SAC gradient step: op counts of the compiled scan body, fusions by shape.

    python benchmarks/sac_update_hlo.py [--obs 27 --act 8] [--plain-adam]

Compiles `Learning.update` (64 gradient steps in a lax.scan, scan_unroll 1, batch 256, 2 x 256) on
this backend and prints, for the scan's loop body (one gradient step), the count of each HLO op
(fusion, dot, copy, ...) and the output shapes of its fusions. Why: on 2 CPU cores the update runs
below the matmul roofline; the dots are a fixed cost, and the count of elementwise fusions and
copies per step is what the optimiser, Polyak averaging and the loop carry add around them.
"""

import argparse
import collections
import re

import guitar_jax  # noqa: F401  (its XLA:CPU flag, as in every other benchmark)
import jax

from guitar_jax.agents import replay as replay_lib
from guitar_jax.agents import sac


def computations(hlo_text: str) -> list[str]:
    return re.split(r"\n(?=\S.*\{\n)", hlo_text)


# "%name = SHAPE op(" where SHAPE is one array type or a tuple of them (a multi-output op).
_INSTRUCTION = re.compile(r"= (\([^)]*\)|\S+) (\w[\w-]*)\(")


def instructions(computation: str) -> list[tuple[str, str]]:
    """(output shape, op name) of each instruction of an HLO computation, its header skipped."""
    return [(m.group(1), m.group(2)) for line in computation.split("\n")[1:] if (m := _INSTRUCTION.search(line))]


def ant_update(grad_steps: int = 64, optimistic: bool = True, obs: int = 27, act: int = 8):
    """(Learning.update, learner, replay buffer) at the benchmarks' sizes: batch 256, 2 x 256, scan_unroll 1."""
    cfg = sac.SACConfig(grad_steps=grad_steps, batch_size=256, scan_unroll=1, optimistic=optimistic)
    learning = sac.make_learning(cfg, obs, act, decay_steps=10**6)
    return learning.update, learning.init(jax.random.key(0)), replay_lib.init(100_000, obs, act)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--obs", type=int, default=27)
    p.add_argument("--act", type=int, default=8)
    p.add_argument("--plain-adam", action="store_true", help="Adam instead of the paper's optimistic Adam")
    args = p.parse_args()
    update, learner, buffer = ant_update(64, not args.plain_adam, args.obs, args.act)
    text = jax.jit(update).lower(learner, buffer, None, jax.random.key(1)).compile().as_text()
    body = max(computations(text), key=lambda c: c.count(" fusion("))  # the scan body has the most
    print(f"{jax.devices()[0].device_kind}; parameter leaves in the learner state: {len(jax.tree.leaves(learner))}")
    ops = instructions(body)
    print("ops per gradient step:", dict(collections.Counter(op for _, op in ops).most_common(8)))
    shapes = collections.Counter(shape for shape, op in ops if op == "fusion")
    tuples = sum(k for shape, k in shapes.items() if shape.startswith("("))
    print(f"fusions by output shape ({tuples} multi-output):")
    for shape, k in shapes.most_common(12):
        print(f"  {k:4d}  {shape}")


if __name__ == "__main__":
    main()
