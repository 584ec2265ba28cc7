"""Env steps/s of `TrainEnv` (auto-reset from a reset buffer) vs raw `jit(vmap(mjx.step))`.

Both run inside `lax.scan` on the same model and batch with random actions; the ratio compares
physics substeps per second (wrapped env steps x substeps vs raw mjx.step calls), measured in
one run. The buffer holds states at uniformly drawn episode steps with alpha = 0.5, so resets
happen at the rate a GUITAR run sees.

--brax adds Brax's own training wrappers (`brax.envs.wrappers.training.wrap`: episode limit and an
auto-reset that selects the env's stored first state with `jnp.where`) around the same MjxEnv, as
Brax's ppo.train / sac.train run it, from the same episode clocks: what our auto-reset (a fresh
draw from the reset distribution through `mjx.forward`, in chunks, only on steps where an episode
ends) costs against Brax's (a select over the whole state on every step, no new start states).

--auto-resets times TrainEnv with each of its auto-reset modes ("chunks": fresh draws in chunks on
steps where episodes end; "pool": pending draws taken with jnp.where, drawn again by `refresh` once
per timed rollout of --steps steps, as PPO and SAC do once per train step; "auto": chunks on a
CPU, pool on a GPU), in alternation with the rest; one table row per mode.

    python benchmarks/env_throughput.py [--envs ant humanoid] [--batch 256] [--steps 100] [--brax]
        [--auto-resets chunks pool]
"""

import argparse
import sys

import jax
import numpy as np
from mujoco import mjx

import guitar_jax as gj
from guitar_jax.envs.wrapper import TrainEnv
from guitar_jax.resets import ResetBuffer

try:
    from benchmarks.common import best_times, machine, write_result
except ImportError:  # run as a script
    from common import best_times, machine, write_result


def reset_buffer(env, n: int = 4096, seed: int = 0) -> ResetBuffer:
    """Start states at uniformly drawn episode steps t (so episodes end at varied times)."""
    keys = jax.random.split(jax.random.key(seed), n)
    qpos, qvel, goal = jax.vmap(env.sample_start)(keys)
    t = np.random.default_rng(seed).integers(0, env.episode_length, n)
    return ResetBuffer.create(env, qpos, qvel, t=t, goal=goal)


MODES = TrainEnv.AUTO_RESETS


def train_env(env, batch: int, buffer: ResetBuffer, alpha: float, mode: str) -> TrainEnv:
    """TrainEnv of one --auto-resets mode."""
    return TrainEnv(env, batch, buffer, alpha=alpha, auto_reset=mode)


def wrapped_rollout(venv: TrainEnv, steps: int):
    def run(state, key):
        state = venv.refresh(state)  # once per rollout, as a PPO / SAC train step does

        def body(carry, k):
            a = jax.random.uniform(k, (venv.num_envs, venv.action_size), minval=-1, maxval=1)
            return venv.step(carry, a), None
        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state
    return jax.jit(run)


def raw_rollout(env, batch: int, substeps: int):
    step = jax.vmap(lambda d: mjx.step(env.mjx_model, d))

    def run(data, key):
        def body(d, k):
            ctrl = jax.random.uniform(k, (batch, env.nu), minval=-1, maxval=1)
            return step(d.replace(ctrl=ctrl)), None
        data, _ = jax.lax.scan(body, data, jax.random.split(key, substeps))
        return data
    return jax.jit(run)


def brax_wrapped(env, batch: int, steps: int, clocks):
    """Brax's training wrappers around env, reset with each env's episode clock set to `clocks`
    (ours' initial t, so episodes end at the same rate at first), and their jitted rollout."""
    from brax.envs.wrappers import training as brax_training

    from guitar_jax.brax_compat import install_brax_shim

    install_brax_shim()
    benv = brax_training.wrap(env, episode_length=env.episode_length)
    state = jax.jit(benv.reset)(jax.random.split(jax.random.PRNGKey(0), batch))  # Brax's raw-key layout
    state = state.replace(info={**state.info, "steps": clocks.astype(state.info["steps"].dtype)})

    def run(state, key):
        def body(carry, k):
            a = jax.random.uniform(k, (batch, env.action_size), minval=-1, maxval=1)
            return benv.step(carry, a), None
        state, _ = jax.lax.scan(body, state, jax.random.split(key, steps))
        return state
    return state, jax.jit(run)


def measure(name: str, batch: int, steps: int, alpha: float = 0.5, brax: bool = False,
            auto_resets: tuple[str, ...] = ("auto",)) -> list[dict]:
    """One row per auto-reset mode (the raw and Brax timings shared)."""
    env = gj.make_env(name)
    buffer = reset_buffer(env)
    substeps = steps * env.n_substeps
    raw = raw_rollout(env, batch, substeps)
    timed, venvs = {}, {}
    for mode in auto_resets:
        venv = venvs[mode] = train_env(env, batch, buffer, alpha, mode)
        state = jax.jit(venv.reset)(jax.random.key(0))  # the same key: the same episode clocks in every mode
        timed[f"wrapped_{mode}"] = (lambda run, st: lambda: run(st, jax.random.key(1)))(wrapped_rollout(venv, steps), state)
    timed["raw"] = lambda: raw(state.pipeline_state, jax.random.key(1))
    if brax:
        brax_state, brax_run = brax_wrapped(env, batch, steps, state.info["t"])
        timed["brax"] = lambda: brax_run(brax_state, jax.random.key(1))
    times = best_times(timed)
    raw_physics_sps = batch * substeps / times["raw"]
    rows = []
    for mode in auto_resets:
        t_wrapped = times[f"wrapped_{mode}"]
        wrapped_env_sps = batch * steps / t_wrapped
        out = {
            "env": name, "batch": batch, "env_steps": steps, "substeps": env.n_substeps, "alpha": alpha,
            "auto_reset": mode, "resolved_auto_reset": venvs[mode].auto_reset,
            "wrapped_env_steps_per_s": wrapped_env_sps,
            "wrapped_physics_steps_per_s": wrapped_env_sps * env.n_substeps,
            "raw_physics_steps_per_s": raw_physics_sps,
            "raw_env_steps_per_s": raw_physics_sps / env.n_substeps,
            "ratio": wrapped_env_sps * env.n_substeps / raw_physics_sps,
        }
        if brax:
            out["brax_wrapped_env_steps_per_s"] = batch * steps / times["brax"]
            out["ratio_vs_brax_wrappers"] = times["brax"] / t_wrapped
        rows.append(out)
    return rows


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=["ant", "humanoid"])
    parser.add_argument("--batch", type=int, default=256)
    parser.add_argument("--steps", type=int, default=100, help="env steps per timed rollout")
    parser.add_argument("--brax", action="store_true", help="also time Brax's training wrappers on the same env")
    parser.add_argument("--auto-resets", nargs="+", default=["auto"], choices=list(MODES),
                        help="TrainEnv auto-reset modes to time (default: auto, TrainEnv's default)")
    args = parser.parse_args(argv)
    rows = [row for name in args.envs
            for row in measure(name, args.batch, args.steps, brax=args.brax, auto_resets=tuple(args.auto_resets))]
    extra = " Brax-wrapped env steps/s | ours / Brax's |" if args.brax else ""
    print(f"| env | batch | auto-reset | wrapped env steps/s | raw MJX env steps/s | ratio (per substep) |{extra} machine |")
    print("|---|---|---|---|---|---|" + ("---|---|" if args.brax else "") + "---|")
    for r in rows:
        cols = (f" {r['brax_wrapped_env_steps_per_s']:,.0f} | {r['ratio_vs_brax_wrappers']:.2f} |" if args.brax else "")
        mode = r["auto_reset"] + (f" ({r['resolved_auto_reset']})" if r["auto_reset"] == "auto" else "")
        print(f"| {r['env']} | {r['batch']} | {mode} | {r['wrapped_env_steps_per_s']:,.0f} | {r['raw_env_steps_per_s']:,.0f} "
              f"| {r['ratio']:.2f} |{cols} {machine()} |")
    command = "python benchmarks/env_throughput.py " + " ".join(argv if argv is not None else sys.argv[1:])
    path = write_result("env_throughput", {"command": command.strip(), "rows": rows})
    print(f"wrote {path}")
    return rows


if __name__ == "__main__":
    main()
