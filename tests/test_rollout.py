"""envs.rollout: the one act -> step -> record scan, on a counter whose every step is known by hand."""

import jax.numpy as jnp
import numpy as np

from guitar_jax.envs.rollout import rollout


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
