"""What both SITL launchers share: ``SitlVehicle`` (the interface: start, takeoff, rtl,
set_mode, pause/resume, stop, the URLs and ports), its errors and the file and port checks.

``SitlVehicleError`` carries a sentence a user can act on; ``VehicleTimeout`` is a wait that
ran out (of vehicle time, or of its wall-clock backstop).
"""

from __future__ import annotations

import logging
import os
import signal
import socket
import subprocess
import time
from pathlib import Path

from bridge.codec import MSG_ID

log = logging.getLogger(__name__)

STOP_GRACE_S = 5.0


class SitlVehicleError(RuntimeError):
    """A SITL vehicle that cannot be started, commanded or flown; the message says why."""


class VehicleTimeout(SitlVehicleError, TimeoutError):
    """A wait that ran out of vehicle time or hit its wall-clock backstop."""


class SitlBinaryMissing(SitlVehicleError, FileNotFoundError):
    """The autopilot's SITL build is not where it was said to be."""


def require_file(path: Path | str, what: str, how_to_get: str, executable: bool = False) -> Path:
    """``path`` resolved, or ``SitlBinaryMissing`` naming it and how to get one."""
    p = Path(path).expanduser().resolve()
    if not p.is_file():
        raise SitlBinaryMissing(f"{what} not found at {p}: {how_to_get}")
    if executable and not os.access(p, os.X_OK):
        raise SitlBinaryMissing(f"{what} at {p} is not executable (chmod +x it): {how_to_get}")
    return p


def tcp_port_free(port: int, host: str = "127.0.0.1") -> bool:
    """True if nothing listens on TCP ``port`` (a bind test; TIME_WAIT does not count)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def udp_port_free(port: int, host: str = "127.0.0.1") -> bool:
    """True if no socket is bound to UDP ``port``."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        try:
            s.bind((host, port))
        except OSError:
            return False
    return True


def tcp_listening(port: int) -> bool:
    """True if some process listens on TCP ``port`` (read from /proc/net/tcp, no connection:
    ArduPlane's SERIAL0 would take a probe for its client)."""
    want = f":{port:04X}"
    try:
        lines = Path("/proc/net/tcp").read_text().splitlines()[1:]
    except OSError:
        return not tcp_port_free(port)
    return any(f[1].endswith(want) and f[3] == "0A" for f in (ln.split() for ln in lines))


class SitlVehicle:
    """The common interface: one autopilot process, its GCS session and its URLs.

    Subclasses set ``tcp_ports``/``udp_ports`` (the ports this instance binds, checked free
    before start and after stop) and the three URLs, implement ``_command()``/``_env()`` and
    the flight methods.
    """

    name = "sitl"
    tcp_ports: tuple[int, ...] = ()
    udp_ports: tuple[int, ...] = ()
    gcs_url: str         # where this launcher's GcsSession connects (pymavlink URLs, all three)
    daemon_url: str      # where the guidance daemon connects
    pose_url: str        # where a camera process reads the vehicle's pose

    def __init__(self, workdir: Path | str, instance: int):
        if not isinstance(instance, int) or not 0 <= instance <= 9:
            raise ValueError(f"instance must be an integer 0..9, got {instance!r}")
        self.workdir = Path(workdir).expanduser().resolve()
        self.instance = instance
        self.proc: subprocess.Popen | None = None
        self.gcs = None                  # a GcsSession once connected
        self._log_file = None

    # ---- the interface ------------------------------------------------------------------
    def _session_ready(self, streams_hz: dict[str, float], wait_vehicle_s: float,
                       backstop_s: float) -> None:
        """Wait for the vehicle's heartbeat and a timestamped message on the GCS session, then
        ask for its streams (message name -> Hz)."""
        g = self._gcs()
        g.wait_until(lambda s: s.system_id is not None and s.t_s is not None, wait_vehicle_s,
                     backstop_s, "a HEARTBEAT and a timestamped message")
        for name, hz in streams_hz.items():
            g.set_message_interval(MSG_ID[name], hz)

    def _gcs(self):
        """The GCS session (a ``GcsSession``), or ``SitlVehicleError`` before ``start``."""
        if self.gcs is None:
            raise SitlVehicleError(f"{self.name}: not started (call start() first)")
        return self.gcs

    def takeoff(self, altitude_m: float, **kw) -> float:
        """Take off and loiter near ``altitude_m`` above home; the vehicle time (s) it got there."""
        raise NotImplementedError

    def rtl(self) -> None:
        raise NotImplementedError

    def set_mode(self, name: str) -> None:
        raise NotImplementedError

    def set_mode_loiter(self) -> None:
        self.set_mode("LOITER")

    def _command(self) -> list[str]:
        raise NotImplementedError

    def _env(self) -> dict[str, str]:
        return dict(os.environ)

    def _prepare(self) -> None:
        """Make the working directory ready (called by ``start`` before the process runs)."""
        self.workdir.mkdir(parents=True, exist_ok=True)

    # ---- the process --------------------------------------------------------------------
    @property
    def log_path(self) -> Path:
        return self.workdir / f"{self.name}.log"

    def ports_in_use(self) -> list[str]:
        """This instance's ports that something holds, as ``"tcp 5772"`` strings."""
        return ([f"tcp {p}" for p in self.tcp_ports if not tcp_port_free(p)]
                + [f"udp {p}" for p in self.udp_ports if not udp_port_free(p)])

    def start(self) -> None:
        """Run the autopilot in its own process group, output to ``log_path``."""
        if self.proc is not None:
            raise SitlVehicleError(f"{self.name} instance {self.instance} is already started")
        busy = self.ports_in_use()
        if busy:
            raise SitlVehicleError(
                f"{self.name} instance {self.instance}: ports already in use ({', '.join(busy)})"
                f": another SITL runs with this instance number; pick another instance")
        self._prepare()
        cmd = self._command()
        log.info("%s: starting %s (cwd %s)", self.name, " ".join(cmd), self.workdir)
        self._log_file = open(self.log_path, "wb")
        self.proc = subprocess.Popen(cmd, cwd=self.workdir, env=self._env(),
                                     stdin=subprocess.DEVNULL, stdout=self._log_file,
                                     stderr=subprocess.STDOUT, start_new_session=True)

    def alive(self) -> str | None:
        """None while the process runs, else a sentence with its exit code and log tail."""
        if self.proc is None:
            return f"{self.name} was not started"
        rc = self.proc.poll()
        if rc is None:
            return None
        return f"{self.name} exited with code {rc} ({self.log_tail()})"

    def log_tail(self, n: int = 3) -> str:
        try:
            lines = self.log_path.read_text(errors="replace").strip().splitlines()
        except OSError:
            return "no log"
        return " | ".join(lines[-n:]) or "empty log"

    def _signal(self, sig: int) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)     # our own process group: start_new_session

    def pause(self) -> None:
        """SIGSTOP the autopilot (its links fall silent; its clock stops)."""
        self._signal(signal.SIGSTOP)

    def resume(self) -> None:
        self._signal(signal.SIGCONT)

    def stop(self, grace_s: float = STOP_GRACE_S) -> int | None:
        """Close the GCS session; SIGTERM the process group, SIGKILL after ``grace_s``."""
        if self.gcs is not None:
            self.gcs.close()
            self.gcs = None
        rc = None
        if self.proc is not None:
            if self.proc.poll() is None:
                self._signal(signal.SIGCONT)      # a paused process cannot handle SIGTERM
                self._signal(signal.SIGTERM)
                try:
                    self.proc.wait(grace_s)
                except subprocess.TimeoutExpired:
                    log.warning("%s: no exit %.0f s after SIGTERM, SIGKILL", self.name, grace_s)
                    self._signal(signal.SIGKILL)
                    self.proc.wait(grace_s)
            try:                                  # children left in the group (PX4's shells)
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            rc = self.proc.returncode
        if self._log_file is not None:
            self._log_file.close()
            self._log_file = None
        self._wait_ports_free()
        return rc

    def _wait_ports_free(self, backstop_s: float = 5.0) -> None:
        deadline = time.monotonic() + backstop_s
        while self.ports_in_use() and time.monotonic() < deadline:
            time.sleep(0.1)

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

