"""Child processes of ``guidance sitl``: how they are started and stopped.

Each child is ``sys.executable -m MODULE`` with ``MAVLINK20=1`` and this checkout on its
``PYTHONPATH`` (so a run from a checkout works without an install), stopped by SIGTERM and,
after a grace period, SIGKILL: only the processes this one started, by their own handles.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

STOP_GRACE_S = 10.0


def python_cmd(module: str, *args) -> list[str]:
    return [sys.executable, "-m", module, *map(str, args)]


def child_env() -> dict:
    env = dict(os.environ)
    env["MAVLINK20"] = "1"
    here = str(Path(__file__).resolve().parent.parent)      # run from a checkout, too
    env["PYTHONPATH"] = here + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def stop_process(proc: subprocess.Popen, grace_s: float = STOP_GRACE_S) -> int:
    """SIGTERM, then SIGKILL after ``grace_s``; the exit code."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(grace_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(grace_s)
    return proc.returncode
