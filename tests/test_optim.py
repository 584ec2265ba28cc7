"""make_optimizer against optimistic Adam worked out by hand (Daskalakis et al. 2018, the paper's OAdam)."""

import jax.numpy as jnp
import numpy as np
import optax
import pytest

from guitar_jax.optim import make_optimizer


def by_hand(grads, lr0, decay_steps=None, optimistic=True, b1=0.9, b2=0.999, eps=1e-8):
    """x_t = x_{t-1} - lr_t (2 r_t - r_{t-1}) (optimistic) or - lr_t r_t (Adam), from x_0 = 0, with
    r_t = m_hat_t / (sqrt(v_hat_t) + eps), r_0 = r_1 and lr_t falling linearly to 0 over decay_steps."""
    x = np.zeros_like(grads[0])
    m, v, r_prev, xs = np.zeros_like(x), np.zeros_like(x), None, []
    for t, g in enumerate(grads, start=1):
        m = b1 * m + (1 - b1) * g
        v = b2 * v + (1 - b2) * g * g
        r = (m / (1 - b1**t)) / (np.sqrt(v / (1 - b2**t)) + eps)
        lr = lr0 * (1 - (t - 1) / decay_steps) if decay_steps else lr0
        x = x - lr * ((2 * r - (r if r_prev is None else r_prev)) if optimistic else r)
        r_prev = r
        xs.append(x.copy())
    return xs


@pytest.mark.parametrize("optimistic, decay_steps", [(True, None), (True, 8), (False, None)])
def test_make_optimizer_matches_the_hand_computed_steps(optimistic, decay_steps):
    grads = np.random.default_rng(0).normal(size=(6, 5))  # float64
    expected = by_hand(grads, 1e-2, decay_steps, optimistic)
    tx = make_optimizer(1e-2, decay_steps=decay_steps, optimistic=optimistic)
    x = jnp.zeros(5)
    state = tx.init(x)
    for g, want in zip(grads, expected):
        u, state = tx.update(jnp.asarray(g, jnp.float32), state, x)
        x = optax.apply_updates(x, u)
        np.testing.assert_allclose(np.asarray(x), want, rtol=1e-4, atol=1e-7)  # float32 against float64
