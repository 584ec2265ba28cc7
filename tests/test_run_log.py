"""RunLog: metrics.jsonl rows, and the TensorBoard events read back from the event file's records."""

import json

import numpy as np
import pytest

from guitar_jax import run as run_lib
from guitar_jax.run_log import RunLog

from cli_helpers import read_scalars


def test_tensorboard_events_hold_the_rows_scalars(tmp_path):
    log = RunLog(tmp_path, "tensorboard")
    log.write({"train/env_steps": 1000, "eval/return": -23.5, "eval/returns": [-20.0, -27.0],
               "disc/loss": float("nan"), "train/iteration": 3})
    log.write({"train/env_steps": 2000, "eval/return": -12.25, "eval/returns": [-10.0, -14.5]})
    log.close()

    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["eval/return"] for r in rows] == [-23.5, -12.25]
    scalars = read_scalars(tmp_path / "tensorboard")
    assert scalars[("eval/return", 1000)] == -23.5 and scalars[("eval/return", 2000)] == -12.25
    assert scalars[("eval/returns/seed1", 1000)] == -27.0 and scalars[("eval/returns/seed0", 2000)] == -10.0
    assert scalars[("train/iteration", 1000)] == 3.0
    assert ("disc/loss", 1000) not in scalars  # a NaN placeholder is not plotted


def test_jsonl_logger_writes_no_events_and_a_bad_name_is_refused(tmp_path):
    RunLog(tmp_path, "jsonl").write({"train/env_steps": 1, "eval/return": 1.0})
    assert (tmp_path / "metrics.jsonl").exists() and not (tmp_path / "tensorboard").exists()
    with pytest.raises(ValueError, match="logger 'wandb' is unknown; valid: jsonl, tensorboard"):
        RunLog(tmp_path, "wandb")


def test_run_stops_when_a_reference_return_is_not_finite():
    cfg = run_lib.load_config("guitar", "pointmass", "cpu")
    run_lib.check_references({"random": -127.3, "expert": -22.3, "pi*": None, "bc": -26.1}, cfg)  # None: not shipped
    with pytest.raises(run_lib.NonFiniteError, match=r"reference returns are not finite for random, bc on pointmass"):
        run_lib.check_references({"random": float("nan"), "expert": -22.3, "pi*": -24.4, "bc": np.inf}, cfg)


def test_print_config_prints_the_resolved_config_and_makes_no_run_folder(tmp_path, capsys):
    assert run_lib.main(["--env", "antmaze_block", "--algo", "mm", "--preset", "paper", "--print-config",
                         "--out", str(tmp_path)]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["env"] == "antmaze_block" and printed["preset"] == "paper" and printed["reward_shift"] == "none"
    assert printed["auto_reset"] in ("chunks", "pool") and not list(tmp_path.iterdir())
