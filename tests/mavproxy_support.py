"""MAVProxy as a test's ground station: started as a user starts it, read from its output and
its own tlog.

``MavProxy.start(tmp, port)`` runs ``python -m MAVProxy.mavproxy --master=udpin:...:PORT``
(the ``mavproxy`` package of the test extras) with its default modules, no console or map,
its log (flushed as it goes), parameters and state in ``tmp`` and ``HOME`` there too, so no
user's ``.mavinit.scr`` or ``.mavproxy`` reaches it. Its standard input is a pipe:
``send(line)`` types a command as at its prompt (``--cmd`` ones run at start),
``wait_for(pattern)`` reads its output until a line matches (``WaitTimeout`` after a
wall-clock backstop), ``stop()`` closes the input (MAVProxy exits on end of input) and ends it
if it lingers. ``messages(types)`` parses its tlog with pymavlink.

``ALARMS`` are the lines MAVProxy prints when something is wrong (a test asserts that none of
them is in the output, and that the lines it expects are).
"""

from __future__ import annotations

import contextlib
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from sitl_support import LOCALHOST, Proc, WaitTimeout, env

from bridge.link import read_tlog

# MAVProxy 1.8.75's words for trouble: FTP retries and failures, the fence, the link, arming,
# GPS, the clock, refused commands, and any Python error it prints
ALARMS = (r"FTP", r"ftp", r"timed out", r"[Ff]ence", r"breach", r"link \S+ down", r"no link",
          r"Arming checks disabled", r"DISARMED", r"GPS fix lost", r"Time has wrapped",
          r"UNSUPPORTED", r"DENIED", r"FAILED", r"TEMPORARILY_REJECTED", r"[Ee]rror",
          r"[Ff]ailed", r"Exception", r"Traceback", r"Unknown command", r"[Bb]attery",
          r"[Ww]arning", r"CRITICAL", r"EMERGENCY")


@dataclass
class MavProxy:
    popen: subprocess.Popen
    out: Path              # its standard output and error
    tlog: Path             # its telemetry log (everything it received and sent)

    @classmethod
    def start(cls, tmp: Path, port: int, cmds: tuple[str, ...] = (),
              name: str = "mavproxy") -> MavProxy:
        state = tmp / name
        state.mkdir(exist_ok=True)
        out, tlog = tmp / f"{name}.out", state / f"{name}.tlog"
        args = [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:{LOCALHOST}:{port}",
                "--logfile", str(tlog), "--state-basedir", str(state)]
        # its tlog flushed as it goes (else the last seconds stay in a buffer at the exit)
        args += ["--cmd", "; ".join(("set flushlogs True", *cmds))]
        e = env()
        e["HOME"] = str(state)
        e.pop("DISPLAY", None)
        popen = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=open(out, "wb"),
                                 stderr=subprocess.STDOUT, env=e, cwd=str(state))
        return cls(popen, out, tlog)

    def send(self, line: str) -> None:
        """Type ``line`` at MAVProxy's prompt."""
        self.popen.stdin.write(line.encode() + b"\n")
        self.popen.stdin.flush()

    def lines(self) -> list[str]:
        return self.out.read_text(errors="replace").splitlines() if self.out.exists() else []

    def wait_for(self, pattern: str, backstop_s: float = 30.0) -> str:
        """The first output line matching ``pattern``, once MAVProxy has printed it."""
        rx = re.compile(pattern)
        give_up = time.monotonic() + backstop_s
        while True:
            hit = next((ln for ln in self.lines() if rx.search(ln)), None)
            if hit is not None:
                return hit
            if self.popen.poll() is not None or time.monotonic() > give_up:
                raise WaitTimeout(f"MAVProxy printed no line matching {pattern!r} within "
                                  f"{backstop_s} s (exit {self.popen.poll()}); it printed:\n"
                                  + "\n".join(self.lines()[-40:]))
            time.sleep(0.1)

    def alarms(self) -> list[str]:
        """The output lines that match one of ``ALARMS``."""
        rx = re.compile("|".join(ALARMS))
        return [ln for ln in self.lines() if rx.search(ln)]

    def messages(self, types) -> list:
        """The messages of ``types`` in MAVProxy's tlog, in its order."""
        return [m for _, m in read_tlog(self.tlog, types)] if self.tlog.exists() else []

    def stop(self, grace_s: float = 10.0) -> int:
        """End of input (MAVProxy exits on it), then as any child: SIGTERM, then kill."""
        if self.popen.poll() is None:
            with contextlib.suppress(OSError):
                self.popen.stdin.close()
            with contextlib.suppress(subprocess.TimeoutExpired):
                self.popen.wait(grace_s)
        return Proc(self.popen, self.out).stop(grace_s)
