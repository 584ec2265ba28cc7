"""Ground-truth evaluation: several policies side by side in one program, each as if alone."""

import jax
import jax.numpy as jnp
import numpy as np

import guitar_jax as gj
from guitar_jax.data import load_named_policy
from guitar_jax.evaluate import make_evaluator, make_joint_evaluator


def test_policies_evaluated_side_by_side_get_their_own_evaluations():
    """make_joint_evaluator runs the shipped pointmass expert and the random policy as one env
    batch; each policy's figures equal its own make_evaluator's for its key, and they differ
    (the expert's -24.8 against the random policy's -126.2 for these keys, 8 episodes)."""
    env = gj.make_env("pointmass")
    expert = load_named_policy("pointmass")
    keys = jnp.stack([jax.random.key(3), jax.random.key(4)])
    joint = make_joint_evaluator(env, (expert.network, None), 8)((expert.params, None), keys)
    alone = (make_evaluator(env, expert.network, 8)(expert.params, keys[0]),
             make_evaluator(env, None, 8)(None, keys[1]))
    for j, a in zip(joint, alone):
        assert set(j) == set(a)
        for name in a:
            np.testing.assert_allclose(np.asarray(j[name]), np.asarray(a[name]), rtol=1e-5, atol=1e-5, err_msg=name)
    assert np.asarray(joint[0]["eval/returns"]).shape == (8,)
    assert float(joint[0]["eval/return"]) > float(joint[1]["eval/return"]) + 50.0
