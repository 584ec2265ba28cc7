"""The run folder's metric log: metrics.jsonl, and with `logger="tensorboard"` TensorBoard events beside it.

    log = RunLog(run_dir, "tensorboard")
    log.write({"train/env_steps": 99_840, "eval/return": -23.3, "eval/returns": [-23.3, -25.0]})
    log.close()

metrics.jsonl is the record the run resumes from and the plots read; TensorBoard's events
(tensorboardX, a dependency of brax) are a view of the same rows: every finite scalar under its
own name, a per-seed list as `<name>/seed<i>`, at step `train/env_steps`.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

LOGGERS = ("jsonl", "tensorboard")


class RunLog:
    """Appends one row per evaluation to run_dir/metrics.jsonl (and to TensorBoard events)."""

    def __init__(self, run_dir: Path, logger: str = "jsonl"):
        if logger not in LOGGERS:
            raise ValueError(f"logger '{logger}' is unknown; valid: {', '.join(LOGGERS)}")
        self.path = Path(run_dir) / "metrics.jsonl"
        self._tb = None
        if logger == "tensorboard":
            from tensorboardX import SummaryWriter  # imported only when asked for: it starts a writer thread

            self._tb = SummaryWriter(logdir=str(Path(run_dir) / "tensorboard"))

    def write(self, row: dict) -> None:
        with open(self.path, "a") as f:
            f.write(json.dumps(row) + "\n")
        if self._tb is not None:
            step = int(row.get("train/env_steps", 0))
            for name, value in row.items():
                for tag, scalar in _scalars(name, value):
                    self._tb.add_scalar(tag, scalar, global_step=step)
            self._tb.flush()

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None


def _scalars(name: str, value) -> list[tuple[str, float]]:
    """(tag, value) pairs of one metrics row entry: a number, or a per-seed list of numbers."""
    if isinstance(value, bool) or value is None:
        return []
    if isinstance(value, (int, float)):
        return [(name, float(value))] if math.isfinite(value) else []
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
        return [(f"{name}/seed{i}", float(v)) for i, v in enumerate(value) if math.isfinite(v)]
    return []
