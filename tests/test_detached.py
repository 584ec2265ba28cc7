"""benchmarks/gpu/detached.sh: a command that outlives the call that started it (the device kills a
call's process group when it returns), waited on by the calls after it, each printing only the
log lines written since the last."""

import os
import signal
import subprocess
from pathlib import Path

SCRIPT = Path(__file__).resolve().parents[1] / "benchmarks" / "gpu" / "detached.sh"
JOB = "for i in 1 2 3 4 5 6; do echo line $i; sleep 0.5; done; exit 7"


def call(cwd: Path, wait_s: int) -> tuple[int, str]:
    """One device-like call: detached.sh in a process group of its own, then that group killed."""
    p = subprocess.Popen(["bash", str(SCRIPT), "job", str(wait_s), "--", "bash", "-c", JOB], cwd=cwd,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    out, _ = p.communicate(timeout=60)
    try:
        os.killpg(p.pid, signal.SIGKILL)  # what the device does to a returned call's processes
    except ProcessLookupError:
        pass
    return p.returncode, out


def test_the_command_survives_its_call_and_the_next_call_waits_for_its_end(tmp_path):
    rc, out = call(tmp_path, 1)
    assert rc == 75 and "started" in out and "still running" in out, out
    first = [line for line in out.splitlines() if line.startswith("line")]
    assert first and "line 6" not in first
    rc, out = call(tmp_path, 30)
    assert rc == 7 and "running (pid" in out and "ended (rc 7)" in out, out
    second = [line for line in out.splitlines() if line.startswith("line")]
    assert first + second == [f"line {i}" for i in range(1, 7)]  # each line once, in order
    rc, out = call(tmp_path, 30)  # once ended, a call reports how, and starts nothing
    assert rc == 7 and "ended before this call" in out and "line" not in out, out


def test_usage_error_names_the_form():
    p = subprocess.run(["bash", str(SCRIPT), "job", "5", "echo"], capture_output=True, text=True)
    assert p.returncode == 2 and "usage: detached.sh NAME WAIT_SECONDS -- COMMAND" in p.stderr
