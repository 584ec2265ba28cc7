"""envs.rollout: the one act -> step -> record scan, on a counter whose every step is known by hand,
and the per-step episode records the solvers turn into metrics."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import guitar_jax as gj
from guitar_jax.agents.sac import episode_metrics
from guitar_jax.envs.rollout import episode_info, rollout
from guitar_jax.envs.wrapper import TrainEnv


def test_rollout_acts_steps_records_and_carries_by_hand():
    # state s, action a = 10 * x (aux = -x), next state s + a; the record sees (s, a, aux, s'),
    # and `carry` (here: + 1) acts after the record, as TrainEnv.refresh does.
    last, rec = rollout(step=lambda s, a: s + a, act=lambda s, x: (10.0 * x, -x),
                        record=lambda s, a, aux, nxt: (s, a, aux, nxt), state=jnp.float32(0.0),
                        xs=jnp.arange(1.0, 4.0), carry=lambda s: s + 1.0)
    s, a, aux, nxt = (np.asarray(r) for r in rec)
    np.testing.assert_array_equal(a, [10.0, 20.0, 30.0])
    np.testing.assert_array_equal(aux, [-1.0, -2.0, -3.0])
    np.testing.assert_array_equal(s, [0.0, 11.0, 32.0])  # 0; 0 + 10 + 1; 11 + 20 + 1
    np.testing.assert_array_equal(nxt, [10.0, 31.0, 62.0])  # before the carry's + 1
    assert float(last) == 63.0


def test_rollout_without_inputs_runs_length_steps():
    last, rec = rollout(step=lambda s, a: s * a, act=lambda s, x: (2.0, None), record=lambda s, a, aux, nxt: s,
                        state=jnp.float32(1.0), xs=None, length=4)
    np.testing.assert_array_equal(np.asarray(rec), [1.0, 2.0, 4.0, 8.0])
    assert float(last) == 16.0


@pytest.mark.parametrize("auto_reset", ["chunks", "pool"])
def test_a_step_the_physics_guard_undid_reaches_the_solvers_metrics(auto_reset):
    """MjxEnv.step undoes a blown-up step and ends its episode; the flag survives TrainEnv's
    auto-reset, so a solver can report the fraction of its env steps undone (1 of 4 here)."""
    env = TrainEnv(gj.make_env("pointmass"), num_envs=4, auto_reset=auto_reset)
    state = jax.jit(env.reset)(jax.random.key(0))
    action = jnp.zeros((4, env.action_size)).at[0].set(jnp.nan)
    done, _, _, resets = episode_info(jax.jit(env.step)(state, action))
    np.testing.assert_array_equal(np.asarray(resets), [1.0, 0.0, 0.0, 0.0])
    assert float(done[0]) == 1.0
    assert float(episode_metrics(done, jnp.zeros(4), jnp.ones(4), resets)["train/physics_reset_fraction"]) == 0.25
