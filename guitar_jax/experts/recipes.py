"""How each shipped policy is trained: env, budget and PPO hyperparameters.

Locomotion recipes are Brax's published PPO settings for Ant and Humanoid (brax/training/
learner configs): 4096 / 2048 envs, unroll 5 / 10, 32 minibatches, reward scale 10 / 0.1.
Brax publishes no PPO setting for Hopper (its training notebook gives Hopper only a SAC one), so
the hopper recipe starts from the Ant one (the same kind of task: forward velocity + healthy bonus,
termination on a fall, 1000 steps) with a longer discount (see the recipe's comment).
Maze recipes add potential-based shaping (experts/shaping.py) and exploring starts along the
start-goal path, because the sparse success reward alone is not found within a GPU-minute budget.
"""

from __future__ import annotations

import dataclasses

from guitar_jax.config import PPOConfig


@dataclasses.dataclass(frozen=True)
class Recipe:
    """env: variant trained on; env_steps: budget; num_envs: batch of the TrainEnv;
    ppo: PPOConfig; shaping_scale: Phi = -scale * geodesic distance (mazes, else None);
    shaping_gamma: discount of the shaping term (1.0: reward = progress along the geodesic, see
    experts/shaping.py for why not the solver's gamma); path_start_alpha: probability of a reset to a random point of the start-goal path (mazes);
    eval_episodes: episodes of the final evaluation."""

    env: str
    env_steps: int
    num_envs: int
    ppo: PPOConfig
    shaping_scale: float | None = None
    shaping_gamma: float = 1.0
    path_start_alpha: float = 0.0
    eval_episodes: int = 64


_ANT_PPO = PPOConfig()  # the defaults are Brax's Ant setting
_HUMANOID_PPO = PPOConfig(unroll_length=10, num_unrolls=16, num_minibatches=32, num_updates_per_batch=8,
                          entropy_cost=1e-3, reward_scale=0.1)
# A saved training state (--state-dir) records its PPO settings, the activation among them;
# experts/resume.py refuses to resume it under others.
_HOPPER_PPO = PPOConfig(gamma=0.995, reward_scale=1.0, entropy_cost=1e-3, lr_schedule="linear")
_MAZE_PPO = PPOConfig(gamma=0.99, reward_scale=1.0)
_POINTMASS_PPO = PPOConfig(unroll_length=10, num_unrolls=4, num_minibatches=8, num_updates_per_batch=4,
                           gamma=0.95, reward_scale=1.0, policy_hidden=(64, 64), value_hidden=(64, 64))

RECIPES: dict[str, Recipe] = {
    # The small CPU task of the tests and the CPU demo (trains in under a minute on 2 cores).
    "pointmass": Recipe("pointmass", 2_000_000, 64, _POINTMASS_PPO),
    # Experts on the default bodies, and the realizable policies pi* on the modified bodies.
    # Budgets: the shipped policies (2026-12-14, H200) had 62M (ant) and 75-82M (humanoid) steps,
    # still improving, and a third of their episodes end before step 1000 (ant: mostly by bouncing
    # above z = 1); 150M is ~175 s (ant, 860k steps/s) and ~425 s (humanoid, 355k steps/s) on an H200.
    "ant": Recipe("ant", 150_000_000, 4096, _ANT_PPO),
    # pi* on the long legs needs twice that to beat the best learner known there (5,246): 150M gave 3,458
    # (2026-12-14), 252M 4,352, 301M 5,506 (H100, 2026-12-23); a constant-lr run past 330M collapsed.
    "ant_long_legs": Recipe("ant_long_legs", 300_000_000, 4096, _ANT_PPO),
    # Hopper (finite-data setting). Ant's PPO (gamma 0.97) learnt to lunge and fall (return 560,
    # mean length 180 at 150.7M steps, H100 2026-12-22): a 33-step horizon does not see the healthy
    # bonus of a 1000-step episode. Hence a longer discount, reward scale 1 (Hopper's ~3 per step),
    # the entropy weight scaled with it, and a linear lr decay to settle the final policy.
    "hopper": Recipe("hopper", 150_000_000, 4096, _HOPPER_PPO),
    "humanoid": Recipe("humanoid", 150_000_000, 2048, _HUMANOID_PPO),
    "humanoid_long_thigh": Recipe("humanoid_long_thigh", 150_000_000, 2048, _HUMANOID_PPO),
    # Maze experts (success >= 90% wanted), shaped, with exploring starts. 2026-12-15, H100
    # (~316k env steps/s): U-maze and block-expert reached success 0.78 / 0.81 at 65.5M steps,
    # stopped by a 250 s budget while still improving; 150M is ~475 s there plus ~60 s compile.
    "antmaze_umaze": Recipe("antmaze_umaze", 150_000_000, 4096, _MAZE_PPO, shaping_scale=1.0, path_start_alpha=0.5),
    "antmaze_block_expert": Recipe("antmaze_block_expert", 150_000_000, 4096, _MAZE_PPO, shaping_scale=1.0,
                                   path_start_alpha=0.5),
    "antmaze_block": Recipe("antmaze_block", 150_000_000, 4096, _MAZE_PPO, shaping_scale=1.0, path_start_alpha=0.5),
}


def get_recipe(name: str) -> Recipe:
    if name not in RECIPES:
        raise KeyError(f"no expert recipe '{name}'; valid: {', '.join(sorted(RECIPES))}")
    return RECIPES[name]
