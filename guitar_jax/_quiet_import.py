"""Imports mujoco.mjx without its two "Failed to import warp" lines on stdout.

mujoco.mjx prints them whenever the optional `warp` GPU backend is not installed, which is
every CPU machine and our GPU image; they read like an error but change nothing for MJX's JAX
backend. Any other line it prints (warp installed but broken, say) is passed through.
"""

import contextlib
import io
import re
import sys

_NOT_INSTALLED = re.compile(r"^Failed to import (mujoco_)?warp: No module named ")


def import_mjx_quietly() -> None:
    if "mujoco.mjx" in sys.modules:
        return
    captured = io.StringIO()
    with contextlib.redirect_stdout(captured):
        import mujoco.mjx  # noqa: F401
    for line in captured.getvalue().splitlines():
        if not _NOT_INSTALLED.match(line):
            print(line)
