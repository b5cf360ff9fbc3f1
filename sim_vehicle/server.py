"""The sim vehicle's MAVLink loop: the world at 50 Hz of vehicle time, paced at ``--speedup``.

One loop, as the SPEC draws it: receive (with the next tick's wall deadline), decode, step the
core (``sim_vehicle.vehicle``), encode, send. Per tick ``t = i dt`` (``sim.vehicle_dt_s``):

1. telemetry that is due at ``t`` (state at ``t``): HEARTBEAT 1 Hz, ATTITUDE 20 Hz,
   GLOBAL_POSITION_INT and LOCAL_POSITION_NED 10 Hz, VFR_HUD 4 Hz, SYS_STATUS 1 Hz,
   BATTERY_STATUS 2 Hz, SYSTEM_TIME 1 Hz, HOME_POSITION 0.1 Hz (rates in vehicle time; the
   messages are built in ``sim_vehicle.streams``), on every output, each on its own schedule:
   MAV_CMD_SET_MESSAGE_INTERVAL and REQUEST_DATA_STREAM change the rates of the link they came
   on only (``streams.StreamRates``), as ArduPilot's per-channel rates do;
2. the camera frame when one is due: DETECTION_FRAME then its DETECTIONs, sent by the camera
   component (MAV_COMP_ID_CAMERA) of our system;
3. the battery's level (a STATUSTEXT when it goes low or critical; on critical the
   ``Autopilot`` goes RTL), the control for the tick (``Autopilot``: the held attitude target,
   the loiter after 3 s without one, or RTL) and the step.

Routing, as ArduPilot routes (``sim_vehicle.routing``): every message heard is first sent on,
as it came, to the other links its target was heard on (a broadcast to all of them), so a
ground station on ``--out`` reaches the daemon on the primary link and hears its messages; the
vehicle handles only what is addressed to it (system 1, component 0, 1 or the camera's 100).
Commands addressed to it from any link are obeyed: SET_ATTITUDE_TARGET, and COMMAND_LONG /
COMMAND_INT with a COMMAND_ACK for every one (``sim_vehicle.vehicle_commands``); a TIMESYNC
request is answered with the vehicle's time, as the autopilots answer it. Ground-station
handshakes (``sim_vehicle.handshakes``): PARAM_REQUEST_LIST / _READ / PARAM_SET are answered
from a small read-only parameter table, the mission protocol with an empty mission, MAVLink
FTP (FILE_TRANSFER_PROTOCOL) as a file system with no files. A field that is NaN or out of
range (``bridge.fields.FieldError``), or an FTP request that does not parse, drops its
message and is counted; with a signing key, the links drop and count unsigned and badly signed
frames, and share one signing state (``bridge.signing.SigningSession``): a signed frame heard
on one link is a replay on all. Forwarded frames keep their signature, as ArduPilot's do.

Start: with ``start="controller"`` (the default) vehicle time stands at 0 until an onboard
controller's HEARTBEAT arrives (the guidance daemon's), so a slow-starting daemon does not
miss the start of the mission; ``"any"`` starts on any peer's heartbeat (a ground station's
too); ``"now"`` starts at once. While it waits, its heartbeat says disarmed and STANDBY (as
ArduPilot's on the ground); a link on which a peer was heard (a ground station that connects
first) gets the whole telemetry at its rates in wall seconds (the state at time 0,
time_boot_ms 0) and every ``WAIT_TEXT_EVERY_S`` a STATUSTEXT saying what the vehicle waits
for, a link that heard no one only the heartbeat, every ``WAIT_HEARTBEAT_S``, as before. A
controller that listens for the vehicle (the daemon does) thus hears it, answers and starts
the clock, without first being handed a clock that stands at 0 (the daemon would then wait
for vehicle time to move before its next heartbeat).
Pacing: tick ``i`` is due at ``wall0 + i dt / speedup``; a loop that falls more than
``MAX_LAG_S`` of wall time behind (the process was paused or starved) re-anchors instead of
racing to catch up, and counts a stall.
"""

from __future__ import annotations

import gc
import json
import logging
import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from bridge import codec, detections, fields, ftp, profiles
from bridge.link import Link
from bridge.signing import SigningSession
from guidance.config import Config
from sim_vehicle import handshakes, streams, vehicle_commands
from sim_vehicle.routing import Router, targets
from sim_vehicle.streams import DEFAULT_PERIOD_US, FIRST_STREAMS, LATER_STREAMS, StreamRates
from sim_vehicle.vehicle import CRITICAL, LOITER, RTL, Autopilot, SimWorld

log = logging.getLogger("sim-vehicle")

SYSID = 1
MAX_LAG_S = 0.05
WAIT_HEARTBEAT_S = 0.5                 # heartbeat period (wall) while waiting, on a silent link
WAIT_TEXT_EVERY_S = 5.0                # wall seconds between the STATUSTEXTs while waiting
RECORD_PATH_EVERY_S = 0.5              # the UAV path in the record: every 0.5 s
OUR_COMPONENTS = (codec.MAV_COMP_ID_AUTOPILOT1, codec.MAV_COMP_ID_CAMERA)


class StartTimeout(TimeoutError):
    """No peer was heard within the start wait."""


@dataclass(frozen=True)
class SimSettings:
    speedup: float = 1.0
    duration_s: float | None = None          # vehicle seconds; None: until stopped
    start: str = "controller"                # controller | any | now
    start_timeout_s: float | None = None     # wall seconds to wait for a peer; None: forever
    attitude_timeout_s: float = 3.0
    progress_every_s: float = 50.0           # vehicle seconds between progress lines

    def __post_init__(self):
        if not (math.isfinite(self.speedup) and self.speedup > 0):
            raise ValueError(f"speedup must be a positive number, got {self.speedup}")
        if self.start not in ("any", "controller", "now"):
            raise ValueError(f"start must be any, controller or now, got {self.start!r}")
        if self.duration_s is not None and not self.duration_s > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")


@dataclass
class SimCounters:
    ticks: int = 0
    stalls: int = 0                  # pacing re-anchored after falling > MAX_LAG_S behind
    max_lag_s: float = 0.0
    rejected_fields: dict = field(default_factory=dict)   # message type -> count
    commands: dict = field(default_factory=dict)          # MAV_CMD id -> count
    handshakes: dict = field(default_factory=dict)        # message type -> count
    ignored: dict = field(default_factory=dict)           # message type -> count


def _bump(d: dict, key) -> None:
    d[key] = d.get(key, 0) + 1


class SimServer:
    """The sim vehicle on one primary link and any number of extra outputs.

    ``url`` and each of ``outs``: a connection string, or a ``Link`` already open (as
    ``bridge.loopback`` makes); ``cameras``: open links for the camera component.
    """

    def __init__(self, cfg: Config, seed: int, url: str | Link, *, outs: tuple = (),
                 settings: SimSettings | None = None, signing_key: bytes | None = None,
                 clock=time.monotonic, cameras: tuple[Link, ...] = ()):
        self.cfg = cfg
        self.seed = seed
        self.settings = settings = settings or SimSettings()
        self.clock = clock
        self.world = SimWorld(cfg, seed)
        self.autopilot = Autopilot(cfg, attitude_timeout_s=settings.attitude_timeout_s)
        self._record_every_ticks = max(1, round(RECORD_PATH_EVERY_S / self.world.dt_s))
        self.origin = fields.GeoOrigin(cfg.origin.lat_deg, cfg.origin.lon_deg,
                                      cfg.origin.alt_amsl_m)
        self.counters = SimCounters()
        self.links: list[Link] = []
        self.cameras: list[Link] = []
        self.params = handshakes.param_table(SYSID, cfg.uav, settings.attitude_timeout_s,
                                             settings.speedup, cfg.sim.loiter_bank_deg)
        self._throttle = 0.0
        self._full_power_w = self.world.fuel.power_w(cfg.uav.max_speed_m_s,
                                                     cfg.uav.max_bank_rad)
        self._accel = 0.0
        self._stop = False
        self._peers: set = set()
        self._last_progress_s = 0.0
        self.track_error_m: float | None = None   # the daemon's published track against truth
        self.record = {"path": [], "steps": [], "frames": []}
        self.started_wall: float | None = None
        self.flying_wall_s: float | None = None
        self.cameras += cameras
        # one signing state for all our links: a frame accepted on one is a replay on another
        session = SigningSession(signing_key) if signing_key is not None else None
        for u in (url, *outs):
            if isinstance(u, Link):           # already open (an in-process bridge.loopback)
                self.links.append(u)
                continue
            self.links.append(Link(u, source_system=SYSID,
                                   source_component=codec.MAV_COMP_ID_AUTOPILOT1,
                                   signing=session and session.signing()))
            if _outgoing(u):
                self.cameras.append(Link(u, source_system=SYSID,
                                         source_component=codec.MAV_COMP_ID_CAMERA,
                                         signing=session and session.signing()))
        for link in self.links:             # what is addressed to others is routed, not dropped
            link.drop_not_for_us = False
        self.rates = {link: StreamRates() for link in self.links}   # each link's own schedule
        self.router = Router(len(self.links), SYSID, OUR_COMPONENTS)
        self._index = {link: i for i, link in enumerate(self.links)}
        self._waiting = False
        if not self.cameras:
            log.warning("no outgoing URL: camera frames go out as the autopilot component")

    # ---- the loop -----------------------------------------------------------------------
    def stop(self) -> None:
        self._stop = True

    def run(self) -> None:
        """Fly until ``duration_s`` of vehicle time or ``stop()``."""
        self.world.warm_up()
        for name in DEFAULT_PERIOD_US:
            self._telemetry(name, 0.0)
        gc.collect()
        gc.freeze()                  # what exists now stays out of the collector's pauses
        self._wait_for_start()
        st, w = self.settings, self.world
        tick_wall_s = w.dt_s / st.speedup
        self.started_wall = wall0 = self.clock()
        tick0 = w.tick
        n_end = None if st.duration_s is None else int(round(st.duration_s / w.dt_s))
        log.info("flying: %g x real time, %s", st.speedup,
                 "no time limit" if n_end is None else f"{st.duration_s:g} s of vehicle time")
        while not self._stop and (n_end is None or w.tick < n_end):
            self._poll_all()
            self._tick()
            due = wall0 + (w.tick - tick0) * tick_wall_s
            lag = self.clock() - due
            if lag > MAX_LAG_S:
                self.counters.stalls += 1
                log.info("t=%.2f s: %.2f s of wall time behind, re-anchoring the pacing",
                         w.t_s, lag)
                wall0, tick0 = self.clock(), w.tick
                continue
            self.counters.max_lag_s = max(self.counters.max_lag_s, lag)
            self._wait_until(due)
        self.flying_wall_s = self.clock() - self.started_wall
        log.info("stopped at t=%.2f s: energy %.3f Wh, observed %s %% of %d frames",
                 w.t_s, w.battery.energy_wh, ", ".join(f"{p:.1f}" for p in w.observed_pct),
                 w.frames)

    def _wait_for_start(self) -> None:
        """Stream the telemetry of time 0 on wall time until the start (see the module)."""
        mode = self.settings.start
        if mode == "now":
            return
        log.info("waiting for %s heartbeat before starting the clock",
                 "an onboard controller's" if mode == "controller" else "a peer's")
        limit = self.settings.start_timeout_s
        wait0 = self.clock()
        give_up = math.inf if limit is None else wait0 + limit
        next_text = next_hb = wait0
        self._waiting = True
        while not self._stop:
            now = self.clock()
            heard = [link for i, link in enumerate(self.links) if self.router.heard_on(i)]
            if now >= next_hb:                  # the links that heard no one: heartbeats
                self._send_heartbeats([link for link in self.links if link not in heard])
                next_hb = now + WAIT_HEARTBEAT_S
            if now >= give_up:
                raise StartTimeout(f"no peer heartbeat within {limit:g} s")
            if self._ready_to_start(mode):
                break
            if heard:                           # the others: the telemetry of time 0
                self._send_due(FIRST_STREAMS + LATER_STREAMS, round((now - wait0) * 1e6), 0.0,
                               heard)
                if now >= next_text:
                    for link in heard:
                        link.send(streams.waiting_text(mode))
                    next_text = now + WAIT_TEXT_EVERY_S
            self._wait_until(min(next_hb, give_up, now + self.world.dt_s if heard else math.inf))
        self._waiting = False
        for rates in self.rates.values():       # vehicle time starts at 0: all due again
            rates.restart()

    def _ready_to_start(self, mode: str) -> bool:
        if mode == "any":
            return bool(self._peers)
        return any(t == codec.MAV_TYPE_ONBOARD_CONTROLLER for (_, _, t) in self._peers)

    def _wait_until(self, deadline_s: float) -> None:
        primary = self.links[0]
        while True:
            msg = primary.recv(deadline_s)
            if msg is None:
                break
            self._handle(msg, primary)
        self._poll_all(skip_primary=True)

    def _poll_all(self, skip_primary: bool = False) -> None:
        now = self.clock()
        for link in self.links[1:] if skip_primary else self.links:
            while (msg := link.recv(now)) is not None:
                self._handle(msg, link)
        for cam in self.cameras:              # the camera takes no commands: drain only
            while cam.recv(now) is not None:
                pass

    # ---- one tick -----------------------------------------------------------------------
    def _tick(self) -> None:
        w, ap = self.world, self.autopilot
        t = w.t_s
        tick_us = w.tick * round(w.dt_s * 1e6)
        # the state the daemon plans from first, then the frame, then the rest of the telemetry
        self._send_due(FIRST_STREAMS, tick_us, t)
        if w.frame_due():
            frame, detected, seq = w.observe()
            u = w.uav
            self._send_camera(detections.encode_frame(frame, seq, u.north_m, u.east_m, w.altitude_m,
                                                 u.bank_rad, 0.0, u.heading_rad))
            self.record["frames"].append({"t_s": t, "detected": detected.tolist(),
                                          "footprint_ne_m": frame.footprint_ne_m.tolist()})
        self._send_due(LATER_STREAMS, tick_us, t)
        if w.tick % w.step_ticks == 0:
            self.record["steps"].append({"t_s": t, "uav": _uav_list(w.uav),
                                         "targets": w.targets.tolist()})
        if w.tick % self._record_every_ticks == 0:
            self.record["path"].append([t, w.uav.north_m, w.uav.east_m])
        self._battery(ap.on_battery(w.battery.remaining_pct), t)
        accel, bank, changed = ap.control(t, w.uav.speed_m_s, w.dt_s, uav=w.uav)
        if changed:
            if ap.loitering:
                why = "LOITER mode" if ap.mode == LOITER else \
                    f"no attitude target for {ap.attitude_timeout_s:g} s"
                log.info("t=%.2f s: %s, loitering at %.0f deg bank", t, why,
                         math.degrees(ap.loiter_bank_rad))
            else:
                log.info("t=%.2f s: attitude targets again, leaving the loiter", t)
        self._accel = accel
        # VFR_HUD's throttle: the power drawn as a share of the envelope's most (no engine)
        self._throttle = min(w.power_w(bank) / self._full_power_w, 1.0)
        w.advance(accel, bank)
        self.counters.ticks += 1
        if w.t_s - self._last_progress_s >= self.settings.progress_every_s - 1e-9:
            self._last_progress_s = w.t_s
            err = "" if self.track_error_m is None else \
                f", track error {self.track_error_m:.1f} m"
            log.info("t=%.0f s: energy %.2f Wh, observed %s %%%s, %s", w.t_s,
                     w.battery.energy_wh, ", ".join(f"{p:.0f}" for p in w.observed_pct), err,
                     "RTL" if ap.mode == RTL else "loitering" if ap.loitering else "guided")

    def _published_track(self, msg) -> None:
        """A ground station's view of the daemon's primary track (CAMERA_TRACKING_GEO_STATUS):
        its distance from the nearest true target, for the progress line."""
        try:
            lat = fields.ranged("CAMERA_TRACKING_GEO_STATUS", "lat", msg.lat * 1e-7, -90, 90)
            lon = fields.ranged("CAMERA_TRACKING_GEO_STATUS", "lon", msg.lon * 1e-7, -180, 180)
        except fields.FieldError:
            _bump(self.counters.rejected_fields, "CAMERA_TRACKING_GEO_STATUS")
            return
        n, e, _ = self.origin.to_ned(lat, lon, self.origin.alt_amsl_m)
        tg = self.world.targets
        self.track_error_m = float(min(math.hypot(n - x[0], e - x[1]) for x in tg))

    def _battery(self, level: str | None, t: float) -> None:
        """Say a new battery level (as ArduPilot's battery monitor does), and the RTL."""
        if level is None:
            return
        b = self.world.battery
        text = f"Battery 1 is {level.lower()} {b.voltage_v:.2f}V used {b.consumed_mah:.0f} mAh"
        log.warning("t=%.2f s: %s", t, text)
        msgs = [codec.encode_statustext(codec.MAV_SEVERITY_WARNING, text)]
        if level == CRITICAL and self.autopilot.mode == RTL:
            log.warning("t=%.2f s: battery failsafe: mode RTL", t)
            msgs.append(codec.encode_statustext(codec.MAV_SEVERITY_CRITICAL,
                                                "Battery failsafe: mode RTL"))
        self._send_all(msgs)

    def _send_due(self, names, tick_us: int, t: float, links: list | None = None) -> None:
        """Each stream due on a link's schedule, to that link (built once a tick; ``links``:
        these only, else all); the camera's heartbeat with the primary link's."""
        for name in names:
            msgs = None
            for link in self.links if links is None else links:
                if not self.rates[link].due(name, tick_us):
                    continue
                msgs = msgs or self._telemetry(name, t)
                for m in msgs:
                    link.send(m)
                if name == "HEARTBEAT" and link is self.links[0] and self.cameras:
                    self._send_camera([streams.camera_heartbeat()])

    def _telemetry(self, name: str, t: float) -> list:
        return streams.telemetry(name, self.world, self.origin, self.autopilot.mode,
                                 self._throttle, t, self.autopilot.battery_level, self._waiting)

    def _send_heartbeats(self, links: list | None = None) -> None:
        """The heartbeat on ``links`` (all), the camera's with the primary link's."""
        links = self.links if links is None else links
        hb = streams.heartbeat(self.autopilot.mode, self._waiting)
        for link in links:
            link.send(hb)
        if self.cameras and self.links[0] in links:
            self._send_camera([streams.camera_heartbeat()])

    def _send_all(self, msgs: list) -> None:
        for link in self.links:
            for m in msgs:
                link.send(m)

    def _send_camera(self, msgs: list) -> None:
        for link in self.cameras or self.links:
            for m in msgs:
                link.send(m)

    # ---- what comes in ------------------------------------------------------------------
    def _handle(self, msg, link: Link) -> None:
        mtype = msg.get_type()
        src = (msg.get_srcSystem(), msg.get_srcComponent())
        route = self.router.route(self._index[link], src, mtype, *targets(msg))
        for i in route.forward:
            self.links[i].forward(msg)
        if not route.local:
            return
        try:
            value = codec.decode(msg)
            if mtype == "FILE_TRANSFER_PROTOCOL":
                value = ftp.decode_ftp(msg)
        except fields.FieldError as e:
            _bump(self.counters.rejected_fields, mtype)
            n = self.counters.rejected_fields[mtype]
            if n <= 3 or n % 100 == 0:
                log.info("rejected %s (%d so far): %s", mtype, n, e)
            return
        for_autopilot = getattr(msg, "target_component", 0) in (0, codec.MAV_COMP_ID_AUTOPILOT1)
        if mtype == "HEARTBEAT":
            key = (*src, value.mav_type)
            if key not in self._peers:
                self._peers.add(key)
                log.info("heard system %d component %d (type %d)", *key)
        elif mtype == "CAMERA_TRACKING_GEO_STATUS":
            self._published_track(msg)
        elif not for_autopilot:                  # for our camera, which takes nothing
            _bump(self.counters.ignored, mtype)
        elif mtype == "SET_ATTITUDE_TARGET":
            axes = profiles.arduplane_axes(value.type_mask)
            self.autopilot.on_target(self.world.t_s, value.roll_rad, axes.roll, axes.throttle)
        elif mtype == "TIMESYNC" and value.tc1_s is None:       # a request: its time back
            link.send(codec.encode_timesync(max(self.world.t_s, 1e-9), value.ts1_s))
        elif mtype in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(mtype, value, src, link)
        elif mtype in ("PARAM_REQUEST_LIST", "PARAM_REQUEST_READ", "PARAM_SET"):
            _bump(self.counters.handshakes, mtype)
            self._reply(link, handshakes.param_replies(msg, mtype, self.params))
        elif mtype == "REQUEST_DATA_STREAM":              # no answer, as ArduPilot gives none
            if self.rates[link].set_data_stream(value.stream_id, value.rate_hz, value.start):
                _bump(self.counters.handshakes, mtype)
            else:
                _bump(self.counters.ignored, mtype)
        elif mtype in ("MISSION_REQUEST_LIST", "MISSION_COUNT", "MISSION_CLEAR_ALL"):
            _bump(self.counters.handshakes, mtype)
            self._reply(link, handshakes.mission_replies(msg, mtype, src))
        elif mtype == "FILE_TRANSFER_PROTOCOL":
            _bump(self.counters.handshakes, mtype)
            answer = handshakes.ftp_reply(value)
            if answer is not None:
                link.send(ftp.encode_ftp(answer, *src))
        else:
            _bump(self.counters.ignored, mtype)

    def _command(self, mtype: str, cmd, src: tuple[int, int], link: Link) -> None:
        """COMMAND_LONG or COMMAND_INT: obeyed, acknowledged to its sender, then any reply."""
        _bump(self.counters.commands, cmd.command)
        w, ap = self.world, self.autopilot
        extra: list = []
        if mtype == "COMMAND_LONG":
            res, extra = vehicle_commands.command_long(
                cmd, ap, w.t_s, self.rates[link], lambda name: self._telemetry(name, w.t_s),
                uid=0x5F17_0000 + self.seed)
        else:
            res = vehicle_commands.command_int(cmd, ap, w.t_s, w.altitude_m)
        link.send(codec.encode_command_ack(cmd.command, res, target_system=src[0],
                                           target_component=src[1]))
        for m in extra:
            link.send(m)

    @staticmethod
    def _reply(link: Link, msgs: list) -> None:
        for m in msgs:
            link.send(m)

    # ---- the record ---------------------------------------------------------------------
    def summary(self) -> dict:
        w, ap, c = self.world, self.autopilot, self.counters
        return {
            "seed": self.seed, "speedup": self.settings.speedup, "t_s": w.t_s,
            "energy_wh": w.battery.energy_wh, "frames": w.frames,
            "detections": w.detections.tolist(), "observed_pct": w.observed_pct,
            "loiter_entries": ap.loiter_entries, "targets_accepted": ap.targets_accepted,
            "throttle_offered": ap.throttle_offered,
            "targets_ignored": ap.targets_ignored, "mode": ap.mode,
            "ticks": c.ticks, "stalls": c.stalls, "max_lag_s": c.max_lag_s,
            "flying_wall_s": self.flying_wall_s,
            "rejected_fields": c.rejected_fields,
            "commands": {str(k): v for k, v in c.commands.items()},
            "handshakes": c.handshakes, "ignored": c.ignored,
            "routing": asdict(self.router.counters),
            "links": [link.counters.snapshot() for link in self.links],
            "signing": [None if (s := link.signing_counters()) is None else asdict(s)
                        for link in self.links],
        }

    def write_record(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps({"summary": self.summary(), **self.record}))

    def close(self) -> None:
        for link in self.links + self.cameras:
            link.close()


def _outgoing(url: str) -> bool:
    """URLs that connect out (a second socket of ours can send on them as another component)."""
    return url.startswith(("udpout:", "tcp:", "udpbcast:"))


def _uav_list(u) -> list[float]:
    return [u.north_m, u.east_m, u.speed_m_s, u.heading_rad, u.bank_rad]
