"""The sim vehicle and the daemon in this process, on a ``bridge.loopback`` net and a fake clock.

``LoopbackSitl`` is ``guidance sitl`` without processes or sockets: a ``SimServer`` and a
``Daemon`` (the real loops, unchanged) on ``LoopbackLink``s, with seeded ``Faults`` on the wire
into each (delays in vehicle seconds at the sim's pace), and one fake wall clock for both.
``SimServer.run()`` is the loop, as in its process: each time it waits for its next tick, the
net's ``on_wait`` steps the daemon (``Daemon.step`` with the deadline now: a poll, until nothing
is left to read) and moves the wall clock to the tick, in steps of at most ``POLL_S`` (the
daemon's own loop polls every 0.05 s). So the same configuration, seeds and faults give the
same run, float for float, however loaded the machine, and the fake wall clock makes the
wall-time rules testable (stale telemetry after 1.5 s, heartbeats): ``pause`` holds the vehicle
while the wall clock runs. What the fake clock cannot show is how long planning takes: a plan
takes no wall time here, so deadline misses are the process tests' business.

Scheduled actions run at a vehicle time (``at``); the daemon can be killed and a new one
started; a second sim can boot on the same daemon (a reboot). Logs of both are kept with the
vehicle time they were written at; daemon events get the fake wall time they happened at.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from bridge import codec
from bridge.loopback import Faults, LoopbackLink, LoopbackNet
from guidance.config import Config
from guidance.daemon import Daemon, DaemonSettings
from sim_vehicle.server import SimServer, SimSettings
from sim_vehicle.vehicle import SimWorld

POLL_S = 0.05                    # fake wall seconds between daemon polls while the sim waits
WALL0_S = 1000.0


class FakeClock:
    """Wall seconds that move only when told."""

    def __init__(self, t_s: float = WALL0_S):
        self.t_s = t_s

    def __call__(self) -> float:
        return self.t_s


@dataclass
class LogLine:
    logger: str
    t_s: float                    # vehicle time when written
    text: str


class _Tap(logging.Handler):
    def __init__(self, rig: LoopbackSitl):
        super().__init__(logging.INFO)
        self.rig = rig

    def emit(self, record: logging.LogRecord) -> None:
        self.rig.log.append(LogLine(record.name, self.rig.vehicle_t_s, record.getMessage()))


@dataclass
class LoopbackSitl:
    """One mission in process. ``to_daemon`` / ``to_vehicle``: faults on the wire into each."""

    cfg: Config
    seed: int = 0
    speedup: float = 20.0
    to_daemon: Faults = field(default_factory=Faults)
    to_vehicle: Faults = field(default_factory=Faults)
    fault_seed: int = 0
    settings: DaemonSettings = field(default_factory=DaemonSettings)
    tlog: object = None                              # the daemon's tlog (stamped on the wall)
    watch: bool = False                              # a ground station on the sim's --out
                                                     # (``out``; the GCS's link ``watcher``)
    controller: object = None                        # fn(link, wall clock) -> the vehicle's
                                                     # peer (step, events); None: a Daemon

    def __post_init__(self):
        self.wall = FakeClock()
        # delays in vehicle seconds at the sim's pace (vehicle time while it keeps its pace;
        # a network runs on while the vehicle is paused or not yet started)
        self.net = LoopbackNet(lambda: self.wall() * self.speedup, seed=self.fault_seed,
                               on_wait=self._on_wait)
        self.log: list[LogLine] = []
        self.events: list[tuple[float, dict]] = []    # (fake wall s, the daemon's event)
        self.attitudes: list[tuple[float, float]] = []   # (t_s, roll_rad) the watcher heard
        self.sim: SimServer | None = None
        self.daemon: Daemon | None = None
        self.daemon_link: LoopbackLink | None = None
        self.vehicle_links: list[LoopbackLink] = []
        self.out: LoopbackLink | None = None
        self.watcher: LoopbackLink | None = None
        self.each_wait: list = []                    # fn(rig), every time the sim waits
        self._actions: list = []                     # (t_s, fn) at a vehicle time
        self._n_events = 0
        self._next_poll_s = 0.0
        self._tap = _Tap(self)
        self._levels = {}
        for name in ("guidance", "sim-vehicle"):
            lg = logging.getLogger(name)
            self._levels[name] = lg.level
            lg.setLevel(logging.INFO)
            lg.addHandler(self._tap)
        self.start_daemon()

    # ---- the parts ----------------------------------------------------------------------
    @property
    def vehicle_t_s(self) -> float:
        return self.sim.world.t_s if self.sim is not None else 0.0

    def start_daemon(self) -> Daemon:
        """A daemon on a new link, joined to the vehicle's links (if a sim is up)."""
        self.daemon_link = self.net.link(
            faults=self.to_daemon, name="daemon", source_system=1,
            source_component=codec.MAV_COMP_ID_ONBOARD_COMPUTER, target_system=1,
            clock=self.wall, wall_clock=self.wall, tlog=self.tlog)
        self.tlog = None                             # the first daemon's only
        self.daemon = self.controller(self.daemon_link, self.wall) if self.controller else \
            Daemon(self.daemon_link, self.cfg, SimWorld(self.cfg, self.seed).prior(),
                   self.settings, wall_clock=self.wall)
        self._n_events = 0
        for v in self.vehicle_links:
            self.net.join(self.daemon_link, v)
        return self.daemon

    def kill_daemon(self) -> None:
        """The daemon gone at once: its link leaves the net, what was on the way is lost."""
        self.daemon_link.close()
        self.daemon, self.daemon_link = None, None

    def boot_sim(self, duration_s: float, seed: int | None = None) -> SimServer:
        """A sim vehicle (vehicle time from 0) on new links joined to the daemon's."""
        self._close_sim()
        self.out = self.watcher = None
        kw = {"source_system": 1, "clock": self.wall}
        primary = self.net.link(faults=self.to_vehicle, name="vehicle",
                                source_component=codec.MAV_COMP_ID_AUTOPILOT1, **kw)
        camera = self.net.link(name="camera", source_component=codec.MAV_COMP_ID_CAMERA, **kw)
        self.vehicle_links = [primary, camera]
        outs = ()
        if self.watch:
            self.out = self.net.link(name="out", source_component=codec.MAV_COMP_ID_AUTOPILOT1,
                                     **kw)
            self.watcher = self.net.link(name="gcs", source_system=255, source_component=190,
                                         target_system=1, clock=self.wall)
            self.net.join(self.out, self.watcher)
            outs = (self.out,)
        if self.daemon_link is not None:
            for v in self.vehicle_links:
                self.net.join(self.daemon_link, v)
        self.sim = SimServer(self.cfg, self.seed if seed is None else seed, primary, outs=outs,
                             cameras=(camera,),
                             settings=SimSettings(speedup=self.speedup, duration_s=duration_s,
                                                  start="controller", start_timeout_s=60.0),
                             clock=self.wall)
        return self.sim

    def fly(self, duration_s: float | None = None, seed: int | None = None) -> None:
        """Boot a sim and fly it to its end (``SimServer.run``), the daemon alongside."""
        self.boot_sim(duration_s or self.cfg.scenario.duration_s, seed)
        self.sim.run()

    def at(self, t_s: float, fn) -> None:
        """Run ``fn(rig)`` once vehicle time has reached ``t_s``."""
        self._actions.append((t_s, fn))
        self._actions.sort(key=lambda a: a[0])

    def idle(self, wall_s: float) -> None:
        """``wall_s`` of wall time in which only the daemon runs (the vehicle paused, gone or
        not yet started)."""
        end = self.wall.t_s + wall_s
        while self.wall.t_s < end - 1e-9:
            self._step_daemon(woken=True)
            self.wall.t_s = min(end, self.wall.t_s + POLL_S)
        self._step_daemon(woken=True)

    def pause(self, wall_s: float):
        """An action: the vehicle stops for ``wall_s`` of wall time (SIGSTOP and SIGCONT)."""
        return lambda rig: rig.idle(wall_s)

    # ---- the records, as the processes write them ---------------------------------------
    def sim_record(self) -> dict:
        return {"summary": self.sim.summary(), **self.sim.record}

    def daemon_record(self) -> dict:
        d = self.daemon
        return {"summary": d.summary(), "samples": d.samples, "plans": d.plans,
                "events": d.events, "flight": d.flight}

    def text(self, logger: str) -> str:
        return "\n".join(line.text for line in self.log if line.logger == logger)

    def close(self) -> None:
        self._close_sim()
        if self.daemon_link is not None:
            self.daemon_link.close()
        for name, level in self._levels.items():
            lg = logging.getLogger(name)
            lg.removeHandler(self._tap)
            lg.setLevel(level)

    def __enter__(self) -> LoopbackSitl:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- the schedule -------------------------------------------------------------------
    def _close_sim(self) -> None:
        """Close the sim's links (kept for their counters)."""
        for link in self.vehicle_links + ([self.watcher] if self.watcher else []):
            link.close()
        if self.sim is not None:
            for link in self.sim.links[1:]:
                link.close()

    def _on_wait(self, timeout_s: float) -> None:
        """The sim waits ``timeout_s`` for its next tick: the rest of the world runs."""
        end = self.wall.t_s + timeout_s
        while True:
            while self._actions and self._actions[0][0] <= self.vehicle_t_s + 1e-9:
                _, fn = self._actions.pop(0)
                fn(self)
            for fn in self.each_wait:
                fn(self)
            self._step_daemon()
            self._watch()
            if self.wall.t_s + POLL_S >= end:
                self.wall.t_s = max(self.wall.t_s, end)
                return
            self.wall.t_s += POLL_S

    def _step_daemon(self, woken: bool = False) -> None:
        """The daemon's loop once: as ``Daemon.run`` wakes when something arrives or its
        ``POLL_S`` deadline passes (always when ``woken``)."""
        d, link = self.daemon, self.daemon_link
        if d is None or not (woken or link.waiting or self.wall.t_s >= self._next_poll_s):
            return
        self._next_poll_s = self.wall.t_s + POLL_S
        while True:
            d.step(self.wall())
            for e in d.events[self._n_events:]:
                self.events.append((self.wall.t_s, e))
            self._n_events = len(d.events)
            if not link.waiting:
                return

    def _watch(self) -> None:
        w = self.watcher
        if w is None:
            return
        while (msg := w.recv(self.wall())) is not None or w.waiting:
            if msg is not None and msg.get_type() == "ATTITUDE":
                a = codec.decode(msg)
                self.attitudes.append((a.time_boot_s, a.roll_rad))
