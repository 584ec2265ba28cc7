"""What the BC roll-in reset buffer holds, and how the learner's episodes end along a run.

Prints (1) what the reset buffer holds next to the expert data and the start states (episode
step t, torso height, how upright the torso is, speed), and (2) along one training run of the
main job's program: the learner's evaluation from start states (return, length, forward
distance), the discriminator's cost f on expert pairs, on the learner's own samples, and on
the buffer's states (with the learner's actions), the shifted reward r = c - f there, and where
16 deterministic episodes from start states end (above or below the healthy z range, upside down).
Written for the finite-data `ant` setting (2026-12-18: README, "At this CPU budget ...").

    python benchmarks/rollin_diagnostics.py --env ant --algo guitar [--set alpha=...]
"""

import argparse
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.config import load_config, parse_sets
from guitar_jax.irl import discriminator as disc_lib

try:
    from benchmarks.expert_episode_ends import first_ends
except ImportError:  # run as a script
    from expert_episode_ends import first_ends


def upright(qpos):
    """World-z component of the torso's z axis (1 upright, -1 upside down); qpos[3:7] = (w, x, y, z)."""
    x, y = qpos[:, 4], qpos[:, 5]
    return 1.0 - 2.0 * (x * x + y * y)


def describe(name: str, qpos: np.ndarray, qvel: np.ndarray, t: np.ndarray | None) -> str:
    q = lambda v: "/".join(f"{x:.2f}" for x in np.quantile(v, [0.1, 0.5, 0.9]))
    up = upright(qpos)
    parts = [f"{name:>10}: n={len(qpos):6d}",
             f"t p10/50/90 {q(t) if t is not None else '-'}",
             f"z {q(qpos[:, 2])}",
             f"upright {q(up)} (<0: {np.mean(up < 0):.1%})",
             f"|v_xy| {q(np.linalg.norm(qvel[:, :2], axis=1))}"]
    return "  ".join(parts)


def main(argv=None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="ant")
    p.add_argument("--algo", default="guitar")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = p.parse_args(argv)

    from guitar_jax.run import _enable_compile_cache, _program

    _enable_compile_cache()
    import guitar_jax as gj

    task = gj.make_env(args.env).task
    low, high = getattr(task, "healthy_z", (None, None))
    if low is None:
        p.error(f"env '{args.env}' has no torso with a healthy z range (this script reads the torso's height "
                "and orientation from qpos[2:7]); use ant, humanoid or one of their variants")
    cfg = load_config(args.algo, args.env, "cpu", overrides={**parse_sets(args.set), "seeds": "1", "seed": str(args.seed)})
    print(f"# {args.algo} on {args.env}, cpu preset, seed {args.seed}, reset={cfg.reset}, alpha={cfg.alpha}, "
          f"reward_shift={cfg.reward_shift}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print("# command: python benchmarks/rollin_diagnostics.py " + " ".join(sys.argv[1:] if argv is None else argv))
    exp, algo, init, chunk, evaluator, per_eval = _program(cfg)
    env, buf = exp.env, exp.resets
    expert = exp.expert
    print(describe("expert", expert.qpos, expert.qvel, expert.t))
    if exp.offline is not None:
        print(describe("offline", exp.offline.qpos, exp.offline.qvel, exp.offline.t))
    starts = jax.vmap(env.reset)(jax.random.split(jax.random.key(1), 512)).pipeline_state
    print(describe("start", np.asarray(starts.qpos), np.asarray(starts.qvel), np.zeros(512)))
    if buf is None:
        print("no reset buffer (start states only)")
    else:
        print(describe("buffer", np.asarray(buf.qpos), np.asarray(buf.qvel), np.asarray(buf.t)))

    dcfg = cfg.disc
    n_probe = 2048
    if buf is not None:
        idx = np.random.default_rng(0).choice(buf.size, n_probe, replace=False)
        probe = jax.vmap(env.reset_to)(buf.qpos[idx], buf.qvel[idx], buf.t[idx],
                                       jax.random.split(jax.random.key(2), n_probe), buf.goal[idx])
        probe_obs = probe.obs

    @jax.jit
    def probe_costs(states, key):
        s = jax.tree.map(lambda x: x[0], states)  # one seed
        policy = algo.policy(s)
        learner = algo.learner_rollout(policy, key)
        params = s.disc.params
        shift = s.solver.reward_params[1] if cfg.reward_shift == "learner_max" else jnp.zeros(())
        out = {"f_expert": disc_lib.cost(dcfg, params, disc_lib.Batch(jnp.asarray(expert.obs), jnp.asarray(expert.action))),
               "f_learner": disc_lib.cost(dcfg, params, learner), "shift": shift}
        if buf is not None:
            act = algo.network.mode(policy, probe_obs)
            out["f_buffer"] = disc_lib.cost(dcfg, params, disc_lib.Batch(probe_obs, act))
        return out

    n_ends = 16

    @jax.jit
    def episode_ends(states, key):
        policy = algo.policy(jax.tree.map(lambda x: x[0], states))  # one seed
        act = lambda obs, k: algo.network.mode(policy, obs)  # deterministic: the step keys go unused
        return first_ends(env, act, jax.random.split(key, n_ends), jax.random.split(key, env.episode_length))

    states = init(jax.random.split(jax.random.key(args.seed), 1))
    print("# env_steps | eval: return, length, x distance (4 episodes, start states) | train ep len | "
          "f: expert / learner / buffer means | c | r = c - f on buffer: mean, share < 0 | where episodes end")
    for i in range(max(1, -(-algo.iterations // per_eval))):
        states, metrics = chunk(states)
        policies = jax.vmap(algo.policy)(states)
        ev = jax.tree.map(lambda x: np.asarray(x)[0], evaluator(policies, jax.random.split(jax.random.key(100 + i), 1)))
        pc = jax.tree.map(np.asarray, probe_costs(states, jax.random.key(200 + i)))
        steps = int(np.asarray(states.solver.env_steps)[0])
        ep_len = float(np.nanmean(np.asarray(metrics.get("train/episode_length", np.nan))))
        line = (f"{steps:8d} | {ev['eval/return']:8.1f} {ev['eval/episode_length']:6.0f} "
                f"{np.mean(ev['eval/x_distances']):6.2f} | {ep_len:6.1f} | "
                f"{pc['f_expert'].mean():7.3f} {pc['f_learner'].mean():7.3f} ")
        if "f_buffer" in pc:
            r = pc["shift"] - pc["f_buffer"]
            line += f"{pc['f_buffer'].mean():7.3f} | {float(pc['shift']):7.3f} | {r.mean():7.3f} {np.mean(r < 0):6.1%}"
        else:
            line += f"      - | {float(pc['shift']):7.3f} |"
        first, q_end = (np.asarray(x) for x in episode_ends(states, jax.random.key(300 + i)))
        ended = first >= 0
        length = np.where(ended, first + 1, env.episode_length)
        z_end, up_end = q_end[ended, 2], upright(q_end[ended])
        line += (f" | {n_ends} det. episodes: median length {np.median(length):.0f}, ended {ended.sum()}"
                 f" (z >= {high:g}: {np.sum(z_end >= high)}, z <= {low:g}: {np.sum(z_end <= low)},"
                 f" upside down: {np.sum(up_end < 0)})")
        print(line, flush=True)


if __name__ == "__main__":
    main()
