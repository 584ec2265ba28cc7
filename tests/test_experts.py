"""Expert training's bad input fails before anything is built or compiled."""

import pytest

from guitar_jax.experts import train


def test_unknown_recipe_lists_the_valid_ones():
    with pytest.raises(KeyError, match="no expert recipe 'antt'; valid: .*ant_long_legs.*pointmass"):
        train.main(["antt"])


def test_num_envs_must_be_positive():
    with pytest.raises(ValueError, match="--num-envs must be > 0, got 0"):
        train.train("pointmass", num_envs=0)


def test_check_reevaluates_a_shipped_policy_here():
    from guitar_jax.experts import check

    r = check.check("pointmass", episodes=8)
    # the shipped pointmass expert (provenance: -23.3) against the uniform random policy (-134.3 over
    # 64 episodes; -91.5 over these 8)
    assert r["env"] == "pointmass" and r["episodes"] == 8 and r["horizon"] == 100
    assert r["full_episodes"] == 1.0  # reach has no termination
    assert r["return_mean"] > -40.0 > -80.0 > r["random_return"]


def test_check_refuses_an_unknown_policy_before_compiling():
    from guitar_jax.experts import check

    with pytest.raises(FileNotFoundError, match="policy 'antt' not found.*Shipped experts: .*humanoid"):
        check.main(["antt"])


@pytest.mark.parametrize("name", ["ant", "ant_long_legs", "humanoid", "humanoid_long_thigh"])
def test_shipped_locomotion_policy_provenance_beats_random(name):
    """The GPU-trained policies ship with a provenance record that says where they came from."""
    from guitar_jax.data import load_named_policy
    from guitar_jax.envs import make_env

    policy = load_named_policy(name)
    meta = policy.meta
    assert meta["env"] == name and meta["fingerprint"] == make_env(name).fingerprint
    assert meta["device"].startswith("gpu") and meta["env_steps"] > 50_000_000
    assert meta["eval_return"] > 20 * max(abs(meta["random_return"]), 1.0)
