"""RunLog: metrics.jsonl rows, and the TensorBoard events read back from the event file's records."""

import json
import struct

import pytest
from tensorboardX.proto import event_pb2

from guitar_jax.run_log import RunLog


def _read_events(path):
    """Every Event of a TensorBoard event file (TFRecord: length, its crc, data, the data's crc)."""
    events, data = [], path.read_bytes()
    i = 0
    while i < len(data):
        (length,) = struct.unpack("<Q", data[i:i + 8])
        events.append(event_pb2.Event.FromString(data[i + 12:i + 12 + length]))
        i += 12 + length + 4
    return events


def test_tensorboard_events_hold_the_rows_scalars(tmp_path):
    log = RunLog(tmp_path, "tensorboard")
    log.write({"train/env_steps": 1000, "eval/return": -23.5, "eval/returns": [-20.0, -27.0],
               "disc/loss": float("nan"), "train/iteration": 3})
    log.write({"train/env_steps": 2000, "eval/return": -12.25, "eval/returns": [-10.0, -14.5]})
    log.close()

    rows = [json.loads(line) for line in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [r["eval/return"] for r in rows] == [-23.5, -12.25]
    files = list((tmp_path / "tensorboard").glob("events.out.tfevents.*"))
    assert len(files) == 1
    scalars = {}
    for event in _read_events(files[0]):
        for v in event.summary.value:
            scalars[(v.tag, event.step)] = v.simple_value
    assert scalars[("eval/return", 1000)] == -23.5 and scalars[("eval/return", 2000)] == -12.25
    assert scalars[("eval/returns/seed1", 1000)] == -27.0 and scalars[("eval/returns/seed0", 2000)] == -10.0
    assert scalars[("train/iteration", 1000)] == 3.0
    assert ("disc/loss", 1000) not in scalars  # a NaN placeholder is not plotted


def test_jsonl_logger_writes_no_events_and_a_bad_name_is_refused(tmp_path):
    RunLog(tmp_path, "jsonl").write({"train/env_steps": 1, "eval/return": 1.0})
    assert (tmp_path / "metrics.jsonl").exists() and not (tmp_path / "tensorboard").exists()
    with pytest.raises(ValueError, match="logger 'wandb' is unknown; valid: jsonl, tensorboard"):
        RunLog(tmp_path, "wandb")
