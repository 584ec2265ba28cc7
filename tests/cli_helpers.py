"""Shared check of what the CLI writes to stderr when it refuses or stops a run."""

import re
import struct
from pathlib import Path

from tensorboardX.proto import event_pb2

STAGE_LINE = re.compile(r"\d\d:\d\d:\d\d \S")  # run.main's stage lines: "HH:MM:SS setting up ..."


def cli_error(err: str) -> str:
    """The error of a CLI's stderr: stage lines (if any), then "error: ..." (to the end). Fails if
    anything else (a traceback, a warning) comes before the error."""
    lines = err.splitlines()
    starts = [i for i, line in enumerate(lines) if line.startswith("error: ")]
    assert starts, err
    before = lines[:starts[0]]
    assert all(STAGE_LINE.match(line) for line in before), err
    return "\n".join(lines[starts[0]:])


def read_scalars(logdir: Path) -> dict:
    """{(tag, step): value} of the one TensorBoard event file in logdir, read record by record
    (TFRecord: uint64 length, its crc, the Event proto, the proto's crc)."""
    files = list(Path(logdir).glob("events.out.tfevents.*"))
    assert len(files) == 1, files
    data, i, scalars = files[0].read_bytes(), 0, {}
    while i < len(data):
        (length,) = struct.unpack("<Q", data[i:i + 8])
        event = event_pb2.Event.FromString(data[i + 12:i + 12 + length])
        for v in event.summary.value:
            scalars[(v.tag, event.step)] = v.simple_value
        i += 12 + length + 4
    return scalars
