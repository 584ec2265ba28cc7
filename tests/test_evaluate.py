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


class _DivergesAfterEnding:
    """pointmass whose episodes end at step 3, after which the reward and done are NaN: what a
    fallen body's physics does when it diverges over the steps left after its episode ended."""

    def __init__(self, env):
        self.env, self.episode_length, self.action_size = env, env.episode_length, env.action_size

    def reset(self, key):
        return self.env.reset(key)

    def step(self, state, action):
        nxt = self.env.step(state, action)
        t = nxt.info["t"]
        nan = jnp.float32(jnp.nan)
        return nxt.replace(reward=jnp.where(t > 3, nan, nxt.reward), done=jnp.where(t > 3, nan, (t >= 3) * 1.0))


def test_nan_physics_after_an_episode_ended_leaves_its_return_finite():
    """The GPU run of 2026-12-22 (humanoid_long_thigh, 15 seeds, 8 reference episodes) printed NaN
    reference returns: the evaluator multiplied each step's reward by `alive`, and 0 * NaN is NaN
    once an ended episode's physics diverged. The return counts the first 3 steps only."""
    env = _DivergesAfterEnding(gj.make_env("pointmass"))
    out = jax.device_get(make_evaluator(env, None, 4)(None, jax.random.key(0)))
    assert np.all(np.isfinite(out["eval/returns"])) and np.all(out["eval/lengths"] == 3)
    assert np.isfinite(out["eval/return"]) and np.isfinite(out["eval/success"])
