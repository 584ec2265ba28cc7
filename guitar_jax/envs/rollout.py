"""The one rollout scan: act, step, record, for `length` steps of a (batched) env inside `lax.scan`."""

from typing import Any, Callable

import jax
import jax.numpy as jnp


def rollout(step: Callable, act: Callable, record: Callable, state, xs, *, length: int | None = None,
            carry: Callable | None = None):
    """Runs act -> step -> record once per element of `xs` (or `length` times with `xs=None`).

    Args:
      step: (state, action) -> the next env state (e.g. `TrainEnv.step`).
      act: (state, x) -> (action, aux); x is this step's slice of `xs` (a key, a (t, key) pair, ...)
        and aux anything the record needs from the policy (None if nothing).
      record: (state, action, aux, next_state) -> this step's pytree of records.
      state: the env state the first action is taken from.
      xs: per-step inputs with a leading axis of the number of steps, or None.
      length: the number of steps where `xs` is None.
      carry: next_state -> the state the next step starts from, applied after the record (e.g.
        `TrainEnv.refresh`, so a record sees the stepped state before its resets are redrawn).

    Returns:
      (last state, records stacked on a leading [steps] axis).
    """

    def body(state, x) -> tuple[Any, Any]:
        action, aux = act(state, x)
        nxt = step(state, action)
        rec = record(state, action, aux, nxt)
        return (carry(nxt) if carry is not None else nxt), rec

    return jax.lax.scan(body, state, xs, length=length)


def record_transition(env) -> Callable:
    """A `record` for a `TrainEnv`: (its Transition, `episode_info` after the step)."""

    def record(state, action, aux, nxt):
        return env.transition(state, action, nxt), episode_info(nxt)

    return record


def episode_info(nxt) -> tuple[jax.Array, jax.Array, jax.Array, jax.Array]:
    """(done, episode return, episode length, physics reset) of a `TrainEnv` state just stepped, for
    the solvers' metrics; physics reset is 1.0 where `MjxEnv.step` undid a step that blew up (0.0
    for an env without the guard)."""
    reset = nxt.metrics.get("physics_reset", jnp.zeros_like(nxt.done))
    return nxt.done, nxt.info["episode_return"], nxt.info["episode_length"], reset
