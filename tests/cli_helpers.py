"""Shared check of what the CLI writes to stderr when it refuses or stops a run."""

import re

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
