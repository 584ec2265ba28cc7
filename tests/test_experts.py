"""Expert training's bad input fails before anything is built or compiled."""

import pytest

from guitar_jax.experts import train


def test_unknown_recipe_lists_the_valid_ones():
    with pytest.raises(KeyError, match="no expert recipe 'antt'; valid: .*ant_long_legs.*pointmass"):
        train.main(["antt"])


def test_num_envs_must_be_positive():
    with pytest.raises(ValueError, match="--num-envs must be > 0, got 0"):
        train.train("pointmass", num_envs=0)
