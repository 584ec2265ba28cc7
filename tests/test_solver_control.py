"""benchmarks/solver_control.py: the control runs SAC only, and says so for the mazes' TD3+BC."""

import pytest

from benchmarks import solver_control
from guitar_jax.config import load_config


def test_the_control_refuses_a_setting_whose_solver_is_not_sac():
    cfg = load_config("mm", env="antmaze_time", preset="paper")
    with pytest.raises(SystemExit, match="uses td3bc .*--set solver=sac"):
        solver_control.make(cfg)
