"""The program of one batched env step: our TrainEnv against Brax's training wrappers.

Lowers (no compile, no run) one step of `TrainEnv` in each --auto-resets mode, of Brax's
`brax.envs.wrappers.training.wrap` around the same MjxEnv (as its ppo.train runs it) and of the bare
`vmap(env.step)`, at --batch envs, and prints per program the StableHLO op count, its
conditionals (`stablehlo.if` / `case`) and loops (`stablehlo.while`), and the bytes of the env
state each step reads and writes. A structural check of the GPU speed gap between the wrappers
(on XLA:GPU each conditional and loop iteration reads its predicate on the host), machine-free.

    python benchmarks/env_step_hlo.py [--env ant] [--batch 4096] [--auto-resets chunks pool]
"""

import argparse
import collections
import re
import sys

import jax
import jax.numpy as jnp

import guitar_jax as gj

try:
    from benchmarks.env_throughput import MODES, reset_buffer, train_env
except ImportError:  # run as a script
    from env_throughput import MODES, reset_buffer, train_env


def op_counts(lowered) -> collections.Counter:
    return collections.Counter(re.findall(r"= \"?(stablehlo\.[a-z_]+)", lowered.as_text()))


def state_bytes(state) -> int:
    return sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(state))


def programs(name: str, batch: int, modes) -> dict:
    from brax.envs.wrappers import training as brax_training

    from guitar_jax.brax_compat import install_brax_shim

    env = gj.make_env(name)
    action = jax.ShapeDtypeStruct((batch, env.action_size), jnp.float32)
    buffer, out = reset_buffer(env), {}
    for mode in modes:
        venv = train_env(env, batch, buffer, 0.5, mode)
        state = jax.eval_shape(venv.reset, jax.random.key(0))
        out[f"TrainEnv {mode}"] = (jax.jit(venv.step).lower(state, action), state)
    install_brax_shim()
    benv = brax_training.wrap(env, episode_length=env.episode_length)
    state = jax.eval_shape(benv.reset, jax.random.split(jax.random.PRNGKey(0), batch))
    out["Brax training wrappers"] = (jax.jit(benv.step).lower(state, action), state)
    state = jax.eval_shape(jax.vmap(env.reset), jax.random.split(jax.random.key(0), batch))
    out["vmap(env.step), no resets"] = (jax.jit(jax.vmap(env.step)).lower(state, action), state)
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ant")
    parser.add_argument("--batch", type=int, default=4096)
    parser.add_argument("--auto-resets", nargs="+", default=["chunks", "pool"], choices=MODES)
    args = parser.parse_args(argv)
    print(f"{args.env}, {args.batch} envs, jax {jax.__version__}")
    print("| program | StableHLO ops | if / case | while | env state MB |")
    print("|---|---|---|---|---|")
    for label, (lowered, state) in programs(args.env, args.batch, args.auto_resets).items():
        c = op_counts(lowered)
        print(f"| {label} | {sum(c.values()):,} | {c['stablehlo.if'] + c['stablehlo.case']} | "
              f"{c['stablehlo.while']} | {state_bytes(state) / 1e6:.1f} |")


if __name__ == "__main__":
    sys.exit(main())
