"""The IRL loop: solver steps on reward -f under a reset distribution, then a no-regret step on f.

    algo = gj.irl.make(cfg, env, expert=expert_ds, resets=gj.resets.from_dataset(offline_ds, env))
    state = algo.init(jax.random.key(0))
    state, metrics = jax.jit(algo.step)(state)                    # one outer iteration
    states = jax.vmap(algo.init)(jax.random.split(key, 8))        # eight seeds at once
    states, metrics = jax.jit(jax.vmap(algo.step))(states)

One outer iteration (`step`):
  1. `solver_calls` calls of the solver's step (SAC, PPO or TD3+BC, `cfg.solver`), `cfg.disc_every` env
     steps in all, on reward r = -f(s, a) (c - f with Config.reward_shift="learner_max", c fixed
     at the last update) with resets drawn from `resets` with probability alpha;
  2. `cfg.learner_trajectories` learner episodes from the start distribution (the solver's
     behaviour policy: stochastic, with gSDE's noise held as the SAC collector holds it), or with
     `cfg.learner_source = "rollout"` (PPO) the (s, a) of the PPO batch's last L = `learner_envs` envs, which
     reset to the start distribution only: L * calls * unroll_length * num_unrolls >=
     learner_trajectories * H samples of the same occupancy measure from the policies of this
     iteration's calls, collected by the batched env steps the PPO rollout takes anyway (the
     separate episodes take H sequential steps of a tiny batch: 1.67 s an iteration on an H100);
  3. one discriminator update against expert (s, a), lr decaying over the outer iterations
     (and, with the shift, c = the new f's highest cost on this iteration's learner samples).
MM, FILTER and GUITAR differ only in `resets` (start states, expert states, offline states).
With `resets` a `Rollin` (reset_mode bc_rollin) the solver resets into a pool of BC roll-ins
drawn afresh at the start of every outer iteration (and at init), from a key folded out of the
state's key: the paper's fresh roll-in per reset, batched.
"""

import dataclasses
import functools
from typing import Any, Callable, NamedTuple

import flax.struct
import jax
import jax.numpy as jnp

from guitar_jax.agents import ppo, sac, td3bc
from guitar_jax.policy import PolicyNetwork, PolicyParams, SDEPolicyNetwork
from guitar_jax.envs.rollout import rollout
from guitar_jax.envs.wrapper import TrainEnv, backend_auto_reset
from guitar_jax.irl import discriminator as disc_lib
from guitar_jax.resets import ResetBuffer, Rollin

# fold_in data of the roll-in pool's key: a stream apart from the splits of the state key.
ROLLIN_STREAM = 0x5EED0042


@flax.struct.dataclass
class IRLState:
    """solver: the SAC/PPO state (its reward_params are f's params, or (params, shift) with
    Config.reward_shift="learner_max"); disc: DiscState;
    key: PRNG key; iteration: [] int32 outer iterations done."""

    solver: Any
    disc: disc_lib.DiscState
    key: jax.Array
    iteration: jax.Array

    @property
    def env_steps(self) -> jax.Array:
        return self.solver.env_steps


class IRL(NamedTuple):
    """init(key) -> IRLState; step(state) -> (state, metrics); policy(state) -> PolicyParams;
    learner_rollout(policy, key) -> discriminator.Batch: the learner episodes of step 2 (the
    discriminator's learner samples, [learner_trajectories * H] (s, a)).
    init comes jitted (it composes with vmap and an outer jit): run eagerly, the MJX reset
    dispatches op by op, 4x slower than its compile.
    reset_pool(state) -> (the solver's reset buffer for step(state), [] fraction of roll-ins that
    fell): a fresh BC roll-in pool per state with a `Rollin`, else the fixed buffer (or None) and 0."""

    init: Callable[[jax.Array], IRLState]
    step: Callable[[IRLState], tuple[IRLState, dict]]
    policy: Callable[[IRLState], PolicyParams]
    network: PolicyNetwork
    learner_rollout: Callable[[PolicyParams, jax.Array], disc_lib.Batch]
    reset_pool: Callable[[IRLState], tuple[ResetBuffer | None, jax.Array]]
    env_steps_per_iteration: int
    iterations: int


def _expert_batch(expert) -> disc_lib.Batch:
    if isinstance(expert, disc_lib.Batch):
        return expert
    return disc_lib.Batch(obs=jnp.asarray(expert.obs, jnp.float32), action=jnp.asarray(expert.action, jnp.float32))


def solver_steps_per_call(cfg, num_envs: int) -> int:
    """Env transitions one call of the solver's step collects."""
    if cfg.solver in ("sac", "td3bc"):
        return getattr(cfg, cfg.solver).train_freq * num_envs
    return cfg.ppo.unroll_length * cfg.ppo.num_unrolls * num_envs


def solver_calls_per_disc_update(cfg) -> int:
    """Solver calls between two discriminator updates: disc_every rounded down to whole calls."""
    return max(1, cfg.disc_every // solver_steps_per_call(cfg, cfg.num_envs))


def iteration_size(cfg) -> tuple[int, int]:
    """(env steps per learner per outer iteration, outer iterations of the run)."""
    per_iteration = solver_calls_per_disc_update(cfg) * solver_steps_per_call(cfg, cfg.num_envs)
    return per_iteration, max(1, cfg.total_env_steps // per_iteration)


def rollout_learner_envs(cfg, calls: int, horizon: int) -> int:
    """L, the start-only envs of the PPO batch that give learner_trajectories * horizon samples
    per outer iteration of `calls` PPO calls. At most num_envs / 32 of them, so that the solver's
    reset mix (alpha) moves by at most 3%; raises ValueError naming the sizes beyond that."""
    per_env = calls * cfg.ppo.unroll_length * cfg.ppo.num_unrolls
    need = cfg.learner_trajectories * horizon
    envs = -(-need // per_env)
    cap = cfg.num_envs // 32
    if envs > cap:
        raise ValueError(
            f"learner_source 'rollout' needs {envs} learner envs (start-only envs of the PPO batch) for learner_trajectories * H = {need} samples "
            f"per discriminator update ({per_env} per env over {calls} PPO call(s)), more than num_envs / 32 = {cap}; "
            "raise num_envs or disc_every, or set learner_source=episodes")
    return envs


def auto_reset_mode(cfg) -> str:
    """cfg.auto_reset made concrete: "chunks" for seeds > 1 (vmapped, a lax.cond runs both
    branches, so the pool would redraw on every solver and learner step), else the backend's."""
    if cfg.auto_reset != "auto":
        return cfg.auto_reset
    return "chunks" if cfg.seeds > 1 else backend_auto_reset()


def make(cfg, env, expert, resets: ResetBuffer | None = None, alpha=None) -> IRL:
    """The IRL algorithm of `cfg` (a guitar_jax.config.Config) on the learner env `env`.

    Args:
      env: the learner's `MjxEnv`.
      expert: expert (s, a): a `guitar_jax.data.Dataset` or a `discriminator.Batch`
        (obs [N, obs], action [N, act]); its model may differ from env's (misspecification).
      resets: the solver's reset distribution: a fixed `ResetBuffer`, a `Rollin` (a BC roll-in
        pool redrawn every outer iteration), or None (start states only); cfg.alpha is the
        probability of drawing from it.
      alpha: that probability in place of cfg.alpha: a float, or a traced [] array (irl/sweep.py
        builds each member's step inside its traced function, from the state's buffer and alpha).
    """
    expert = _expert_batch(expert)
    if expert.obs.shape[1] != env.observation_size or expert.action.shape[1] != env.action_size:
        raise ValueError(f"expert data has obs/action sizes {expert.obs.shape[1]}/{expert.action.shape[1]}, "
                         f"env '{env.name}' has {env.observation_size}/{env.action_size}")
    alpha = (cfg.alpha if alpha is None else alpha) if resets is not None else 0.0
    calls = solver_calls_per_disc_update(cfg)
    horizon = env.episode_length
    learner_envs = rollout_learner_envs(cfg, calls, horizon) if cfg.learner_source == "rollout" else 0
    terminations = cfg.learner_terminations
    auto_reset = auto_reset_mode(cfg)
    rollin = resets if isinstance(resets, Rollin) else None
    if rollin is not None:  # a buffer of the pool's shapes to build on; every step swaps in a fresh pool
        resets = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), jax.eval_shape(rollin.draw, jax.random.key(0))[0])
    venv = TrainEnv(env, cfg.num_envs, resets=resets, alpha=alpha, learner_envs=learner_envs, terminations=terminations,
                    auto_reset=auto_reset)
    per_iteration, iterations = iteration_size(cfg)
    dcfg = cfg.disc
    shifted = cfg.reward_shift == "learner_max"
    reward_fn = functools.partial(disc_lib.shifted_reward if shifted else disc_lib.reward, dcfg)
    disc_template = jax.eval_shape(lambda k: disc_lib.init(dcfg, env.observation_size, env.action_size, k),
                                   jax.random.key(0))
    # Placeholder params with the right structure; init replaces them with the real f.
    placeholder = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), disc_template.params)
    # reward_params: f's params, or (params, shift) with cfg.reward_shift (see Config.reward_shift).
    reward_params = (lambda params, shift: (params, shift)) if shifted else (lambda params, shift: params)
    placeholder = reward_params(placeholder, jnp.zeros((), jnp.float32))

    def make_agent(venv: TrainEnv):
        if cfg.solver == "sac":
            return sac.make(dataclasses.replace(cfg.sac, total_env_steps=cfg.total_env_steps), venv, reward_fn, placeholder)
        if cfg.solver == "td3bc":  # constant learning rates: no schedule horizon to pass
            return td3bc.make(cfg.td3bc, venv, reward_fn, placeholder)
        return ppo.make(dataclasses.replace(cfg.ppo, total_env_steps=cfg.total_env_steps), venv, reward_fn, placeholder,
                        learner_envs=learner_envs)

    agent = make_agent(venv)

    def reset_pool(state_key: jax.Array) -> tuple[ResetBuffer | None, jax.Array]:
        if rollin is None:
            return resets, jnp.zeros((), jnp.float32)
        return rollin.draw(jax.random.fold_in(state_key, ROLLIN_STREAM))

    def solver_on(pool: ResetBuffer | None):
        """The solver's functions resetting into `pool` (the same functions unless roll-in)."""
        return agent if rollin is None else make_agent(venv.with_resets(pool))
    learner_env = TrainEnv(env, cfg.learner_trajectories, terminations=terminations, auto_reset=auto_reset)

    def init(key: jax.Array) -> IRLState:
        k_solver, k_disc, k_state = jax.random.split(key, 3)
        d = disc_lib.init(dcfg, env.observation_size, env.action_size, k_disc)
        solver = solver_on(reset_pool(key)[0]).init(k_solver).replace(reward_params=reward_params(d.params, jnp.zeros((), jnp.float32)))
        return IRLState(solver=solver, disc=d, key=k_state, iteration=jnp.zeros((), jnp.int32))

    # gSDE (SAC's paper preset): the learner behaves as the SAC collector does, one noise matrix
    # per env drawn every train_freq steps and held in between, not fresh noise every step.
    sde_hold = cfg.sac.train_freq if cfg.solver == "sac" and isinstance(agent.network, SDEPolicyNetwork) else 0

    def learner_rollout(policy: PolicyParams, key: jax.Array) -> disc_lib.Batch:
        """cfg.learner_trajectories full episodes from the start distribution: [n * H] (s, a)."""
        k_reset, k_run = jax.random.split(key)
        state = learner_env.reset(k_reset)
        network, n = agent.network, cfg.learner_trajectories
        if sde_hold:  # all windows' matrices drawn at once: [windows, n, latent, act]
            windows = -(-horizon // sde_hold)
            noise = network.exploration_matrices(policy, jax.random.fold_in(k_run, 1), windows * n)
            noise = noise.reshape((windows, n) + noise.shape[1:])
            act = lambda obs, t, k: network.sample_with(policy, obs, noise[t // sde_hold])
        else:
            act = lambda obs, t, k: network.sample(policy, obs, k)[0]

        # refresh after every step: the learner's samples never repeat a start state (a no-op but in the pool).
        xs = (jnp.arange(horizon), jax.random.split(k_run, horizon))
        _, (obs, action) = rollout(learner_env.step, lambda state, x: (act(state.obs, *x), None),
                                   lambda state, action, aux, nxt: (state.obs, action), state, xs,
                                   carry=learner_env.refresh)
        flat = lambda x: x.reshape((-1, x.shape[-1]))
        return disc_lib.Batch(obs=flat(obs), action=flat(action))

    def step(state: IRLState) -> tuple[IRLState, dict]:
        key, k_learner, k_expert, k_sample, k_disc = jax.random.split(state.key, 5)
        # f is state.disc's (a caller may have swapped it in); the shift stays the last update's.
        shift = state.solver.reward_params[1] if shifted else None
        solver = state.solver.replace(reward_params=reward_params(state.disc.params, shift))
        pool, fell = reset_pool(state.key)
        active = solver_on(pool)
        if learner_envs:  # samples [calls, U * T * L, ...] of the PPO batch's learner envs
            def call(s, _):
                s, metrics, samples = active.step_with_samples(s)
                return s, (metrics, samples)

            solver, (solver_metrics, samples) = jax.lax.scan(call, solver, None, length=calls)
            flat = lambda x: x.reshape((-1, x.shape[-1]))
            learner = disc_lib.Batch(obs=flat(samples.obs), action=flat(samples.action))
        else:
            solver, solver_metrics = jax.lax.scan(lambda s, _: active.step(s), solver, None, length=calls)
            learner = learner_rollout(agent.policy(solver), k_learner)
        expert_batch = disc_lib.sample_batch(k_expert, expert, dcfg.batch_size)
        learner_batch = disc_lib.sample_batch(k_sample, learner, dcfg.batch_size)
        d, disc_metrics = disc_lib.update(dcfg, state.disc, expert_batch, learner_batch, k_disc, iterations)
        metrics = {k: jnp.nanmean(v) for k, v in solver_metrics.items()}
        metrics.update(disc_metrics)
        metrics["train/env_steps"] = solver.env_steps
        metrics["train/iteration"] = state.iteration + 1
        if rollin is not None:
            metrics["resets/rollin_fell"] = fell
        shift = None
        if shifted:  # the new f's highest cost on this iteration's learner samples: r = shift - f >= 0 on all of them
            shift = jnp.max(disc_lib.cost(dcfg, d.params, learner))
            metrics["disc/reward_shift"] = shift
        new = state.replace(solver=solver.replace(reward_params=reward_params(d.params, shift)), disc=d, key=key,
                            iteration=state.iteration + 1)
        return new, metrics

    return IRL(init=jax.jit(init), step=step, policy=lambda s: agent.policy(s.solver), network=agent.network,
               learner_rollout=learner_rollout, reset_pool=lambda s: reset_pool(s.key), env_steps_per_iteration=per_iteration, iterations=iterations)
