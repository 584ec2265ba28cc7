"""Why GUITAR's BC roll-ins fall: the roll-in policy's sampled actions against its mode.

At the paper's protocol on `ant` (no generative model, docs/results.md) `resets/rollin_fell` was
0.90 for GUITAR, whose roll-in policy is BC(pi_E + pi_B), and 0.16 for FILTER's BC(pi_E): nine in
ten of GUITAR's roll-in resets fell before their t and went back to the start state, so GUITAR ran
nearly as MM. The reading to test: the BC fit to pi_B's trembled data (a quarter of its actions
uniform at random) has a wide Gaussian, whose samples make the ant fall although its mode does
not. This trains each algorithm's roll-in policy as the run does (`experiment.bc_policy` on its
reset sources, the preset's BC), then for each of `resets.Rollin`'s two action rules:
  - draws a pool exactly as the IRL loop does (`Rollin.draw`): the fraction of slots that fell,
    and the t the learner is handed;
  - rolls --episodes whole episodes from start states: the episode lengths (a fall ends one) and
    the ground-truth return;
and the policy's mean pre-tanh std on the expert's states and on the states its episodes visit.

    python benchmarks/rollin_fell.py [--env ant] [--preset paper] [--pool 256] [--episodes 128] [--algos guitar]
"""

import argparse
import time

import jax
import jax.numpy as jnp
import numpy as np

from guitar_jax.config import load_config
from guitar_jax.envs import make_env
from guitar_jax.experiment import bc_policy, load_data, reset_sources
from guitar_jax.resets import ROLLIN_ACTIONS, Rollin

try:
    from benchmarks.common import write_result
except ImportError:  # run as a script
    from common import write_result

ALGOS = ("guitar", "filter")  # the two that roll in: BC(pi_E + pi_B) and BC(pi_E)


def episodes(rollin: Rollin, n: int, key: jax.Array):
    """n whole episodes of the roll-in policy from start states: (length [n], return [n], the
    policy's mean pre-tanh std on the states it visits [n]); an episode ends at the task's
    termination (the learner's setting) or the horizon."""
    env, horizon = rollin.env, rollin.env.episode_length

    def body(carry, k):
        state, alive, length, ret, std_sum = carry
        std = jnp.exp(rollin.network.distribution(rollin.params, state.obs)[1]).mean(axis=-1)
        std_sum = std_sum + jnp.where(alive, std, 0.0)
        state = jax.vmap(env.step)(state, rollin.act(state.obs, k))
        ret = ret + jnp.where(alive, state.reward, 0.0)
        length = length + alive.astype(jnp.int32)
        alive = alive & (state.done == 0) if rollin.terminations else alive
        return (state, alive, length, ret, std_sum), None

    k_start, k_act = jax.random.split(key)
    start = jax.vmap(env.reset)(jax.random.split(k_start, n))
    init = (start, jnp.ones((n,), bool), jnp.zeros((n,), jnp.int32), jnp.zeros((n,)), jnp.zeros((n,)))
    (_, _, length, ret, std_sum), _ = jax.lax.scan(body, init, jax.random.split(k_act, horizon))
    return length, ret, std_sum / jnp.maximum(length, 1)


def measure(algo: str, env_name: str, preset: str, pool: int, n_episodes: int, sets: dict, seed: int) -> dict:
    cfg = load_config(algo, env_name, preset, sets)
    env = make_env(cfg.env)
    expert, offline = load_data(cfg)
    sources = reset_sources(cfg, expert, offline)
    t0 = time.time()
    network, params = bc_policy(cfg, sources, jax.random.key(seed))
    fit_s = time.time() - t0
    _, log_std = network.distribution(params, jnp.asarray(expert.obs))
    row = {"algo": algo, "reset": cfg.reset, "bc_pairs": int(sum(len(d.obs) for d in sources)),
           "bc_steps": cfg.bc.steps, "bc_fit_s": round(fit_s, 1),
           "pre_tanh_std_on_expert_states": float(jnp.mean(jnp.exp(log_std))), "actions": {}}
    for actions in ROLLIN_ACTIONS:
        rollin = Rollin(env, network, params, pool, terminations=cfg.learner_terminations, actions=actions)
        t0 = time.time()
        buffer, fell = jax.jit(rollin.draw)(jax.random.key(seed + 1))
        t = np.asarray(buffer.t)
        length, ret, std = (np.asarray(x) for x in jax.jit(lambda k: episodes(rollin, n_episodes, k))(jax.random.key(seed + 2)))
        row["actions"][actions] = {
            "rollin_fell": float(fell), "handed_t_median": float(np.median(t)), "handed_t_mean": float(t.mean()),
            "handed_t0_fraction": float(np.mean(t == 0)),
            "episode_length_median": float(np.median(length)),
            "episode_length_quartiles": [float(q) for q in np.percentile(length, [25, 75])],
            "episodes_to_horizon": float(np.mean(length == env.episode_length)),
            "episode_return_mean": float(ret.mean()), "episode_return_median": float(np.median(ret)),
            "pre_tanh_std_on_visited_states": float(std.mean()),
            "seconds": round(time.time() - t0, 1)}
    return row


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="ant")
    p.add_argument("--preset", default="paper")
    p.add_argument("--pool", type=int, default=256, help="roll-in pool slots drawn per action rule")
    p.add_argument("--episodes", type=int, default=128, help="whole episodes from start states per action rule")
    p.add_argument("--bc-steps", type=int, default=0, help="BC gradient steps (0: the preset's)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--algos", nargs="+", default=list(ALGOS), choices=ALGOS)
    args = p.parse_args()
    sets = {"bc.steps": args.bc_steps} if args.bc_steps else {}
    rows = []
    for algo in args.algos:
        row = measure(algo, args.env, args.preset, args.pool, args.episodes, sets, args.seed)
        rows.append(row)
        for actions, r in row["actions"].items():
            print(f"{args.env} {algo} (BC on {row['reset']}, {row['bc_pairs']} pairs, std {row['pre_tanh_std_on_expert_states']:.3f}) "
                  f"{actions}: rollin_fell {r['rollin_fell']:.2f}, handed t median {r['handed_t_median']:.0f}; "
                  f"episodes from start: length median {r['episode_length_median']:.0f}, "
                  f"{100 * r['episodes_to_horizon']:.0f}% to the horizon, return mean {r['episode_return_mean']:.0f}, "
                  f"std on visited states {r['pre_tanh_std_on_visited_states']:.3f}",
                  flush=True)
    name = f"rollin_fell-{args.env}-{args.preset}" + ("" if args.algos == list(ALGOS) else "-" + "-".join(args.algos))
    print(write_result(name, {"pool": args.pool, "episodes": args.episodes, "seed": args.seed, "rows": rows}))


if __name__ == "__main__":
    main()
