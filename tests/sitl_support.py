"""Helpers for the loopback tests of the sim vehicle, the daemon and ``guidance sitl``.

Processes are started as a user would start them (``python -m sim_vehicle.cli``,
``python -m guidance.daemon_cli``) on ephemeral loopback ports. Every wait is bounded twice: in
vehicle time (what the test is about) and by a wall-clock backstop that raises ``WaitTimeout``.
"""

from __future__ import annotations

import json
import os
import signal
import struct
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from bridge import codec
from bridge.dialect import fovtrack
from bridge.link import Link, free_udp_port

REPO = Path(__file__).resolve().parent.parent
LOCALHOST = "127.0.0.1"


class WaitTimeout(AssertionError):
    """A bounded wait ran out of wall time."""


def measured_mission():
    """The mission the daemon's fault and hostile-world tests were measured on: the default
    of before lookahead became the product's (robust NBO at 1:5, one target at 500 m, 400 s).
    Their figures (turning energy, which frames each seeded fault hits, the restart's
    estimates) are that mission's; the product's own mission flies in test_sitl_mission.py
    and against the real autopilots."""
    from guidance.config import with_overrides
    from guidance.sitl import default_config
    return with_overrides(default_config(), {"mode": "robust", "planner.lambda2": 5.0})


def env() -> dict:
    e = dict(os.environ)
    e["MAVLINK20"] = "1"
    e["PYTHONPATH"] = str(REPO) + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def write_config(tmp: Path, cfg) -> Path:
    path = tmp / "config.yaml"
    path.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    return path


@dataclass
class Proc:
    """A child process with its log file."""

    popen: subprocess.Popen
    log: Path
    record: Path | None = None

    def stop(self, grace_s: float = 10.0) -> int:
        if self.popen.poll() is None:
            self.popen.send_signal(signal.SIGTERM)
            try:
                self.popen.wait(grace_s)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(grace_s)
        return self.popen.returncode

    def kill(self) -> None:
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait(10.0)

    def pause(self) -> None:
        self.popen.send_signal(signal.SIGSTOP)

    def resume(self) -> None:
        self.popen.send_signal(signal.SIGCONT)

    def wait(self, timeout_s: float) -> int:
        try:
            return self.popen.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise WaitTimeout(f"{self.log.stem} did not exit within {timeout_s} s; log: "
                              f"{self.text()[-800:]}") from None

    def text(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def data(self) -> dict:
        return json.loads(self.record.read_text())


def _spawn(module: str, args: list, log: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", module, *map(str, args)],
                            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=open(log, "wb"), env=env(), cwd=str(log.parent))


def start_sim(tmp: Path, cfg_path: Path, url: str, *, seed: int = 0, speedup: float = 20.0,
              duration_s: float = 60.0, outs: tuple = (), start: str = "controller",
              name: str = "sim", extra: tuple = ()) -> Proc:
    record = tmp / f"{name}.json"
    args = ["--mavlink", url, "--scenario", cfg_path, "--seed", seed, "--speedup", speedup,
            "--duration", duration_s, "--start", start, "--start-timeout", 60,
            "--record", record, *extra]
    for o in outs:
        args += ["--out", o]
    log = tmp / f"{name}.log"
    return Proc(_spawn("sim_vehicle.cli", args, log), log, record)


def start_daemon(tmp: Path, cfg_path: Path, url: str, *, cue: Path | None = None,
                 name: str = "daemon", extra: tuple = ()) -> Proc:
    record = tmp / f"{name}.json"
    args = ["--mavlink", url, "--config", cfg_path, "--tlog", tmp / f"{name}.tlog",
            "--record", record, *extra]
    if cue is not None:
        args += ["--cue", cue]
    log = tmp / f"{name}.log"
    return Proc(_spawn("guidance.daemon_cli", args, log), log, record)


def write_cue(tmp: Path, cfg, seed: int) -> Path:
    from sim_vehicle.vehicle import SimWorld

    path = tmp / "cue.yaml"
    SimWorld(cfg, seed).prior().save(path)
    return path


@dataclass
class Watcher:
    """A ground station on a sim's ``--out``: reads telemetry, tracks vehicle time."""

    link: Link
    t_s: float = 0.0
    attitudes: list = field(default_factory=list)     # (t_s, roll_rad)
    seen: dict = field(default_factory=dict)           # type -> count

    @classmethod
    def listen(cls) -> tuple[Watcher, int]:
        port = free_udp_port()
        return cls(Link(f"udpin:{LOCALHOST}:{port}", source_system=255, source_component=190,
                        target_system=1)), port

    def pump(self, wall_s: float = 0.05):
        """Read for up to ``wall_s``; the last message or None."""
        end = time.monotonic() + wall_s
        last = None
        while (msg := self.link.recv(end)) is not None:
            last = msg
            mtype = msg.get_type()
            self.seen[mtype] = self.seen.get(mtype, 0) + 1
            if mtype == "ATTITUDE":
                a = codec.decode(msg)
                self.t_s = max(self.t_s, a.time_boot_s)
                self.attitudes.append((a.time_boot_s, a.roll_rad))
        return last

    def until_vehicle_time(self, t_s: float, backstop_s: float = 30.0) -> None:
        """Read until the vehicle's clock reaches ``t_s`` (WaitTimeout after ``backstop_s``)."""
        give_up = time.monotonic() + backstop_s
        while self.t_s < t_s:
            if time.monotonic() > give_up:
                raise WaitTimeout(f"vehicle time {self.t_s:.2f} s did not reach {t_s} s within "
                                  f"{backstop_s} s of wall time; {self.link.counters}")
            self.pump(0.05)

    def until(self, pred, backstop_s: float, what: str) -> None:
        """Keep reading until ``pred()`` holds (WaitTimeout after ``backstop_s``)."""
        give_up = time.monotonic() + backstop_s
        while not pred():
            if time.monotonic() > give_up:
                raise WaitTimeout(f"{what}: not within {backstop_s} s of wall time")
            self.pump(0.05)
        self.pump(0.05)

    def rolls_between(self, t0: float, t1: float) -> list[float]:
        return [r for t, r in self.attitudes if t0 <= t <= t1]

    def close(self) -> None:
        self.link.close()


def wait_until(pred, backstop_s: float, what: str, poll_s: float = 0.1) -> None:
    give_up = time.monotonic() + backstop_s
    while not pred():
        if time.monotonic() > give_up:
            raise WaitTimeout(f"{what}: not within {backstop_s} s of wall time")
        time.sleep(poll_s)


def read_tlog(path: Path) -> list[tuple[float, object]]:
    """(unix_s, message) of every record of a .tlog, parsed with the shipped dialect."""
    data = path.read_bytes()
    mav = fovtrack.MAVLink(None)
    mav.robust_parsing = True
    out, i = [], 0
    while i + 8 <= len(data):
        (usec,) = struct.unpack(">Q", data[i:i + 8])
        i += 8
        n = data[i + 1] + (12 if data[i] == fovtrack.PROTOCOL_MARKER_V2 else 8)
        if data[i] == fovtrack.PROTOCOL_MARKER_V2 and data[i + 2] & 1:   # signed
            n += 13
        msgs = mav.parse_buffer(data[i:i + n]) or []
        out += [(usec * 1e-6, m) for m in msgs]
        i += n
    return out


def fly_while(sim, daemon, sender, backstop_s: float = 60.0) -> None:
    """Wait for the sim to finish while ``sender(stop_event)`` runs in a thread; then stop
    the thread and the daemon (always, even when the wait fails)."""
    import threading

    stop = threading.Event()
    t = threading.Thread(target=sender, args=(stop,), daemon=True)
    t.start()
    try:
        sim.wait(backstop_s)
    finally:
        stop.set()
        t.join(5.0)
        daemon.stop()


def turning_energy_wh(energy_wh: float, speeds_m_s, dt_s: float) -> float:
    """The energy spent turning: ``energy_wh`` less that of straight-and-level flight at the
    speeds flown, ``sum P(V_k, 0) dt / 3600`` over speeds sampled every ``dt_s`` (Table I's
    level column, ``guidance.models.fuel``). Zero for a straight-and-level flight."""
    from guidance.models.fuel import FuelTable

    table = FuelTable.paper()
    return energy_wh - sum(table.power_w(v, 0.0) for v in speeds_m_s) * dt_s / 3600.0
