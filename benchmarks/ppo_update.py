"""PPO update throughput of guitar_jax.agents.ppo: minibatch updates/s and their matmul FLOPs.

`ppo.make` runs unchanged on a null env (the TrainEnv interface, with next obs a cheap function
of obs and action), so one timed `agent.step` is ppo.py's own update: the policy forward of the
rollout, the normaliser update, `num_updates_per_batch` epochs of `num_minibatches` gradient steps
of its loss (each computing its minibatch's GAE, Brax's order), with next to no env cost; the
best of --rounds timed steps.

    python benchmarks/ppo_update.py [--envs 256] [--rounds 3]

FLOPs: matmul FLOPs from the layer sizes (forward 1x, backward with weight grads 2x) of the
policy and value nets on each minibatch, plus V of each unroll's last next obs, plus the
batch-wide forwards of a step (rollout policy; V(s') for truncations); and XLA's cost analysis of the compiled step, which counts a
while-loop body (the minibatch scan) once.
"""

import argparse
import time

import jax
import jax.numpy as jnp
from brax.envs.base import State

from guitar_jax.agents import ppo
from guitar_jax.types import Transition


class NullEnv:
    """B envs with the TrainEnv interface whose step costs a few elementwise ops."""

    def __init__(self, num_envs: int, obs_size: int, action_size: int):
        self.num_envs, self.observation_size, self.action_size = num_envs, obs_size, action_size

    def reset(self, key):
        b = self.num_envs
        zero = jnp.zeros((b,))
        info = {"episode_return": zero, "episode_length": jnp.zeros((b,), jnp.int32), "truncation": zero,
                "last_obs": jnp.zeros((b, self.observation_size))}
        obs = jax.random.normal(key, (b, self.observation_size))
        return State(pipeline_state=None, obs=obs, reward=zero, done=zero, metrics={}, info={**info, "last_obs": obs})

    def step(self, state, action):
        drive = jnp.mean(action, axis=-1, keepdims=True)
        obs = 0.9 * state.obs + 0.1 * jnp.tanh(drive + state.obs)
        reward = -jnp.sum(jnp.square(action), axis=-1)
        info = {**state.info, "last_obs": obs, "episode_return": state.info["episode_return"] + reward,
                "episode_length": state.info["episode_length"] + 1}
        return state.replace(obs=obs, reward=reward, info=info)

    def refresh(self, state):
        return state

    def transition(self, prev, action, state):
        zero = jnp.zeros_like(state.reward)
        return Transition(obs=prev.obs, action=action, reward=state.reward, discount=1.0 - zero,
                          next_obs=state.info["last_obs"], truncation=zero)


def mlp_macs(sizes) -> int:
    return sum(a * b for a, b in zip(sizes[:-1], sizes[1:]))


def analytic_flops(cfg: ppo.PPOConfig, num_envs: int, obs: int, act: int) -> dict:
    """Matmul FLOPs of one minibatch update and of one whole step (all epochs and minibatches)."""
    batch = cfg.num_unrolls * cfg.unroll_length * num_envs
    mb = batch // cfg.num_minibatches
    p = mlp_macs([obs, *cfg.policy_hidden, 2 * act])
    v = mlp_macs([obs, *cfg.value_hidden, 1])
    # + V of the last next obs of each of the minibatch's unrolls (its GAE)
    per_minibatch = 2 * mb * 3 * (p + v) + 2 * (mb // cfg.unroll_length) * v
    updates = cfg.num_updates_per_batch * cfg.num_minibatches
    step = updates * per_minibatch + 2 * batch * p + 2 * batch * v  # rollout policy, V(s') for truncations
    return {"batch": batch, "minibatch": mb, "updates_per_step": updates,
            "flop_per_minibatch_update": per_minibatch, "flop_per_step": step}


def flops_of(compiled) -> float:
    cost = compiled.cost_analysis()
    if isinstance(cost, list):
        cost = cost[0]
    return float(cost.get("flops", float("nan"))) if cost else float("nan")


def make(cfg: ppo.PPOConfig, num_envs: int, obs: int = 27, act: int = 8, seed: int = 0):
    """(fn, state, info): fn(state) -> state runs one ppo step (state donated); info holds FLOPs."""
    agent = ppo.make(cfg, NullEnv(num_envs, obs, act))
    state = jax.jit(agent.init)(jax.random.key(seed))
    fn = jax.jit(lambda s: agent.step(s)[0], donate_argnums=0)
    compiled = fn.lower(state).compile()
    info = analytic_flops(cfg, num_envs, obs, act)
    info["xla_flop_per_step_loop_bodies_once"] = flops_of(compiled)
    return compiled, state, info


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--envs", type=int, default=256)
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args(argv)
    fn, state, info = make(ppo.PPOConfig(), args.envs)
    state, best = fn(state), float("inf")
    for _ in range(args.rounds):
        jax.block_until_ready(state)
        t0 = time.perf_counter()
        state = fn(state)
        jax.block_until_ready(state)
        best = min(best, time.perf_counter() - t0)
    print({**info, "step_s": best, "minibatch_updates_per_s": info["updates_per_step"] / best,
           "gflop_per_s": info["flop_per_step"] / best / 1e9})


if __name__ == "__main__":
    main()
