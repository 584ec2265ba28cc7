"""`TrainEnv`: batching, episode limits and auto-reset from a reset distribution, in one wrapper."""

import copy

import jax
import jax.numpy as jnp
from brax.envs.base import State

from guitar_jax.envs.core import MjxEnv
from guitar_jax.envs.tasks import F32
from guitar_jax.envs.reset_buffer import ResetBuffer
from guitar_jax.types import Transition


class TrainEnv:
    """B copies of an `MjxEnv`, vmapped, with auto-reset.

    When an episode ends (termination, or `t >= episode_length`) the env resets: with probability
    `alpha` (a float; or, with `resets`, a traced [] array: a sweep member's, irl/sweep.py) to a
    uniformly drawn `ResetBuffer` state (episode clock set to its t, so H - t steps remain), else
    to the env's start distribution. The last `learner_envs` envs always reset to the start
    distribution: their transitions are the IRL loop's learner samples (learner_source
    "rollout"). Every reset is a fresh draw through `jax.vmap(env.reset_to)`, in one of two ways
    (`auto_reset`):

    - "chunks": on a step where episodes end (one `lax.cond`), the done envs are reset in chunks
      of B/16 (`_auto_reset`): the cost follows how many ended. Best on a CPU, where a reset's
      cost is its envs' work.
    - "pool": every env holds a pending reset state, drawn ahead, and takes it with a `jnp.where`
      when its episode ends (as cheap as Brax's reset to the first state). Best on a GPU, where a
      batch of B resets costs about what a chunk does, and the chunks' loop, gathers and scatters
      cost more than the physics they save. The pending states are drawn again, all B in one
      batch, when `refresh(state)` is called and some env has taken its pending state since the
      last draw. PPO and SAC call it once per train step, so `step` holds no conditional (on
      XLA:GPU a `lax.cond` reads its predicate on the host: a sync per env step). An env whose
      episode ends twice between refreshes takes the same pending state again (Brax's
      AutoResetWrapper always resets an env to its one first state); a caller that wants every
      reset a fresh draw refreshes after every step.
    - "auto" (default): "chunks" on a CPU, "pool" on a GPU or TPU.

    Every reset is a draw of the same distribution (in the pool, an env's repeats between
    refreshes are the same draw), so the modes agree in distribution, not bit for bit.

    `terminations=False` ignores the task's termination (a fall, a maze's success): episodes then
    end only at the time limit, a fixed horizon (the IRL learner's with Config.learner_terminations
    false).

    Extra `info` per env: `rng` (reset key), `truncation` (1.0 when the time limit ended it),
    `last_obs` (this step's next obs, before auto-reset), `episode_return` / `episode_length`
    (of the running episode; on a `done` step, those of the episode that just ended); with
    auto_reset "pool" also `reset_pending` (the pending reset states: pipeline_state, obs, info)
    and `reset_pending_used` (bool: the env has taken its pending state since it was drawn).
    """

    AUTO_RESETS = ("auto", "chunks", "pool")

    def __init__(self, env: MjxEnv, num_envs: int, resets: ResetBuffer | None = None, alpha: float = 0.0,
                 episode_length: int | None = None, learner_envs: int = 0, terminations: bool = True,
                 auto_reset: str = "auto"):
        if num_envs <= 0:
            raise ValueError(f"num_envs must be > 0, got {num_envs}")
        if not 0 <= learner_envs <= num_envs:
            raise ValueError(f"learner_envs must lie in [0, num_envs={num_envs}], got {learner_envs}")
        traced_alpha = isinstance(alpha, jax.core.Tracer)  # a sweep's per-member alpha (irl/sweep.py)
        if traced_alpha and resets is None:
            raise ValueError("a traced alpha needs a ResetBuffer (resets=...); pass resets or a float alpha")
        if not traced_alpha and not 0.0 <= alpha <= 1.0:
            raise ValueError(f"alpha (probability of a reset-buffer reset) must lie in [0, 1], got {alpha}")
        if not traced_alpha and alpha > 0 and resets is None:
            raise ValueError(f"alpha={alpha} needs a ResetBuffer (resets=...); pass resets or alpha=0")
        if auto_reset not in self.AUTO_RESETS:
            raise ValueError(f"auto_reset must be one of {', '.join(self.AUTO_RESETS)}, got {auto_reset!r}")
        if resets is not None:
            resets.check(env)
        self.auto_reset = backend_auto_reset() if auto_reset == "auto" else auto_reset
        self.env = env
        self.num_envs = num_envs
        self.resets = resets
        self.alpha = alpha if traced_alpha else float(alpha)
        # Resets draw from the buffer only where they can: a traced alpha may be > 0.
        self.draws_from_buffer = resets is not None and (traced_alpha or self.alpha > 0)
        self.learner_envs = int(learner_envs)
        self.terminations = bool(terminations)
        self.episode_length = int(episode_length or env.episode_length)
        # Envs reset per chunk when episodes end (see _auto_reset); B/16 fits typical end rates.
        self.reset_chunk = max(1, num_envs // 16)
        if self.episode_length <= 0:
            raise ValueError(f"episode_length must be > 0, got {self.episode_length}")

    @property
    def observation_size(self) -> int:
        return self.env.observation_size

    @property
    def action_size(self) -> int:
        return self.env.action_size

    def with_resets(self, resets: ResetBuffer) -> "TrainEnv":
        """This env resetting into `resets` instead (a refreshed BC roll-in pool): same model and
        size, so functions built on either trace to the same program, the buffer being data."""
        if self.resets is None:
            raise ValueError("with_resets swaps a reset buffer; build the TrainEnv with one (resets=...) first")
        shapes = lambda b: [jnp.shape(x) for x in jax.tree.leaves(b)]
        if shapes(resets) != shapes(self.resets):
            raise ValueError(f"with_resets needs a buffer of the same size and fields as this env's "
                             f"({self.resets.size} states), got {resets.size}")
        resets.check(self.env)
        swapped = copy.copy(self)
        swapped.resets = resets
        return swapped

    def _buffer_allowed(self, idx: jax.Array) -> jax.Array:
        """Whether env `idx` may reset from the buffer (not one of the last `learner_envs`)."""
        return idx < self.num_envs - self.learner_envs

    def _reset_one(self, rng: jax.Array, buffer_allowed: jax.Array | bool = True) -> State:
        k_start, k_pick, k_sample, k_env = jax.random.split(rng, 4)
        qpos, qvel, goal = self.env.sample_start(k_start)
        t = jnp.zeros((), jnp.int32)
        if self.draws_from_buffer:
            use = (jax.random.uniform(k_pick) < self.alpha) & buffer_allowed
            bq, bv, bt, bg = self.resets.sample(k_sample)
            qpos, qvel = jnp.where(use, bq, qpos), jnp.where(use, bv, qvel)
            t, goal = jnp.where(use, bt, t), jnp.where(use, bg, goal)
        return self.env.reset_to(qpos, qvel, t, k_env, goal)

    def _with_wrapper_info(self, state: State, rng: jax.Array) -> State:
        zero = jnp.zeros(rng.shape[:1], F32)
        info = {**state.info, "rng": rng, "truncation": zero, "last_obs": state.obs,
                "episode_return": zero, "episode_length": jnp.zeros(rng.shape[:1], jnp.int32)}
        return state.replace(info=info)

    def reset(self, rng: jax.Array) -> State:
        """B states drawn from the reset distribution; leaves [B, ...]."""
        keys = jax.random.split(rng, self.num_envs)
        reset_keys, carry_keys = jax.vmap(jax.random.split, out_axes=1)(keys)
        allowed = self._buffer_allowed(jnp.arange(self.num_envs))
        state = self._with_wrapper_info(jax.vmap(self._reset_one)(reset_keys, allowed), carry_keys)
        if self.auto_reset == "pool":
            used = jnp.ones((self.num_envs,), bool)  # nothing pending yet: draw it now
            pending, used, carry = self._draw_pending(None, used, state.info["rng"])
            state = state.replace(info={**state.info, "rng": carry, "reset_pending": pending,
                                        "reset_pending_used": used})
        return state

    def step(self, state: State, action: jax.Array) -> State:
        """One step of every env. action: [B, act]."""
        info = state.info
        stepped = jax.vmap(self.env.step)(state.replace(info={k: info[k] for k in self._env_keys(info)}), action)
        terminated = stepped.done if self.terminations else jnp.zeros_like(stepped.done)
        over_time = (stepped.info["t"] >= self.episode_length).astype(F32)
        done = jnp.maximum(terminated, over_time)
        truncation = over_time * (1.0 - terminated)
        fresh = state.done > 0  # these envs were reset at the end of the previous step
        new_info = {**stepped.info, "rng": info["rng"], "truncation": truncation, "last_obs": stepped.obs,
                    "episode_return": jnp.where(fresh, 0.0, info["episode_return"]) + stepped.reward,
                    "episode_length": jnp.where(fresh, 0, info["episode_length"]) + 1}
        if self.auto_reset == "pool":
            new_info.update({k: info[k] for k in ("reset_pending", "reset_pending_used")})
            return self._take_pending(stepped.replace(done=done, info=new_info))
        stepped = stepped.replace(done=done, info=new_info)
        return jax.lax.cond(jnp.any(done > 0), self._auto_reset, lambda s: s, stepped)

    @staticmethod
    def _env_keys(info: dict) -> list[str]:
        wrapper = {"rng", "truncation", "last_obs", "episode_return", "episode_length", "reset_pending",
                   "reset_pending_used"}
        return [k for k in info if k not in wrapper]

    def _draw_pending(self, pending: dict | None, used: jax.Array, rng: jax.Array):
        """(pending, used, rng) with fresh reset states for the `used` envs (all B are drawn:
        on a GPU one batch costs about what a few envs do), the others' pending states kept."""
        reset_keys, carry_keys = jax.vmap(jax.random.split, out_axes=1)(rng)
        fresh = jax.vmap(self._reset_one)(reset_keys, self._buffer_allowed(jnp.arange(self.num_envs)))
        fresh = {"pipeline_state": fresh.pipeline_state, "obs": fresh.obs, "info": fresh.info}
        if pending is not None:
            fresh = jax.tree.map(lambda new, old: _where_rows(used, new, old), fresh, pending)
        return fresh, jnp.zeros_like(used), carry_keys

    def refresh(self, state: State) -> State:
        """With auto_reset "pool": new pending reset states for the envs that took theirs since the
        last draw (all B drawn, in one batch, if any did; one `lax.cond`). Otherwise the state
        unchanged. Call it between batches of steps (PPO and SAC do, once per train step)."""
        if self.auto_reset != "pool":
            return state
        info = state.info
        pending, used, rng = jax.lax.cond(jnp.any(info["reset_pending_used"]), self._draw_pending,
                                          lambda p, u, r: (p, u, r), info["reset_pending"],
                                          info["reset_pending_used"], info["rng"])
        return state.replace(info={**info, "rng": rng, "reset_pending": pending, "reset_pending_used": used})

    def _take_pending(self, state: State) -> State:
        """Done envs take their pending reset state (taken again if taken since the last refresh)."""
        info, done = state.info, state.done > 0
        env_keys = self._env_keys(info)
        pending, used, rng = info["reset_pending"], info["reset_pending_used"], info["rng"]
        pick = lambda new, old: _where_rows(done, new, old)
        ps = jax.tree.map(pick, pending["pipeline_state"], state.pipeline_state)
        env_info = jax.tree.map(pick, pending["info"], {k: info[k] for k in env_keys})
        info = {**info, **env_info, "rng": rng, "reset_pending": pending, "reset_pending_used": used | done}
        return state.replace(pipeline_state=ps, obs=pick(pending["obs"], state.obs), info=info)

    def _auto_reset(self, state: State) -> State:
        """Resets the done envs in chunks of `reset_chunk`, so the cost follows how many ended.

        A full-batch reset would run `mjx.forward` on all B envs whenever any one ends; with
        B = 256 and humanoid falls that is every step. Chunks gather up to K done envs with
        `nonzero(size=K)`, reset them, and scatter back (`mode='drop'` skips the padding).
        """
        batch, chunk = self.num_envs, self.reset_chunk
        env_keys = self._env_keys(state.info)

        def body(carry):
            s, remaining = carry
            idx = jnp.nonzero(remaining, size=chunk, fill_value=batch)[0]
            rng = s.info["rng"][jnp.minimum(idx, batch - 1)]
            reset_keys, carry_keys = jax.vmap(jax.random.split, out_axes=1)(rng)
            fresh = jax.vmap(self._reset_one)(reset_keys, self._buffer_allowed(idx))

            def put(old, new):
                return old.at[idx].set(new, mode="drop")

            ps = jax.tree.map(put, s.pipeline_state, fresh.pipeline_state)
            env_info = jax.tree.map(put, {k: s.info[k] for k in env_keys}, fresh.info)
            info = {**s.info, **env_info, "rng": put(s.info["rng"], carry_keys)}
            s = s.replace(pipeline_state=ps, obs=put(s.obs, fresh.obs), info=info)
            return s, remaining.at[idx].set(False, mode="drop")

        # episode_return / episode_length keep the finished episode's totals on this step; the
        # next step starts counting from zero for the envs that reset.
        state, _ = jax.lax.while_loop(lambda c: jnp.any(c[1]), body, (state, state.done > 0))
        return state

    def transition(self, prev: State, action: jax.Array, state: State) -> Transition:
        """The Transition of the step prev --action--> state (next_obs before auto-reset)."""
        return Transition(
            obs=prev.obs,
            action=action,
            reward=state.reward,
            discount=1.0 - state.done * (1.0 - state.info["truncation"]),
            next_obs=state.info["last_obs"],
            truncation=state.info["truncation"],
        )


def backend_auto_reset() -> str:
    """What auto_reset="auto" picks on this JAX backend: "chunks" on a CPU, else "pool"."""
    return "chunks" if jax.default_backend() == "cpu" else "pool"


def _where_rows(mask: jax.Array, new: jax.Array, old: jax.Array) -> jax.Array:
    """Row b of `new` where mask[b], else of `old` (leaves [B, ...], mask [B])."""
    return jnp.where(mask.reshape(mask.shape + (1,) * (old.ndim - 1)), new, old)
