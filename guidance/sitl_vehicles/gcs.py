"""``GcsSession``: the ground-station link a SITL launcher flies its autopilot with.

One ``bridge.link.Link`` (any pymavlink URL: ``tcp:`` for ArduPlane's SERIAL0, ``udpout:`` for
PX4's GCS port; the fovtrack dialect, which includes common.xml, so every message used here
decodes) and one background thread that owns all reading: it sends a GCS heartbeat every
``1 / heartbeat_hz`` seconds of wall time (the autopilots' link-loss checks count vehicle time,
so wall-time heartbeats are more than often enough at any speedup), reads every message in one
loop (never ``recv_match``, which throws the others away), keeps the latest vehicle state and
appends a sample-and-hold telemetry trace every ``trace_period_s`` of vehicle time.

Vehicle time is the autopilot's ``time_boot_ms`` (``bridge.clock.VehicleClock``), so a wait
means the same flight at any speedup; every wait also has a wall-clock backstop and raises
``VehicleTimeout`` with what it waited for and the last STATUSTEXTs. Sending is serialised by
a lock (the heartbeat thread and the caller share pymavlink's sequence counter).
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from bridge.clock import VehicleClock
from bridge.codec import (
    MAV_AUTOPILOT_INVALID,
    MAV_AUTOPILOT_PX4,
    MAV_CMD_DO_SET_MODE,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_RESULT_ACCEPTED,
    MAV_TYPE_GCS,
    encode_command_long,
    encode_heartbeat,
    encode_set_message_interval,
)
from bridge.dialect import fovtrack as mavlink
from bridge.link import Link, LinkError
from guidance.sitl_vehicles.launcher import SitlVehicleError, VehicleTimeout

log = logging.getLogger(__name__)

GCS_SYSTEM_ID = 255              # what both autopilots count GCS heartbeats from
GCS_COMPONENT_ID = 190           # MAV_COMP_ID_MISSIONPLANNER
AUTOPILOT_COMPONENT_ID = 1
PREARM_BIT = mavlink.MAV_SYS_STATUS_PREARM_CHECK
# PARAM_VALUE integer types and their struct codes. PX4 sends integers bytewise (the int's
# four bytes in the float field); ArduPilot casts them to float.
INT_PARAM_TYPES = {mavlink.MAV_PARAM_TYPE_UINT8: "<B", mavlink.MAV_PARAM_TYPE_INT8: "<b",
                   mavlink.MAV_PARAM_TYPE_UINT16: "<H", mavlink.MAV_PARAM_TYPE_INT16: "<h",
                   mavlink.MAV_PARAM_TYPE_UINT32: "<I", mavlink.MAV_PARAM_TYPE_INT32: "<i"}


def decode_bytewise(value: float, param_type: int) -> int:
    """The integer whose bytes a bytewise PARAM_VALUE carries in its float ``param_value``."""
    raw = struct.pack("<f", value)
    fmt = INT_PARAM_TYPES[param_type]
    return struct.unpack_from(fmt, raw)[0]


class CommandRefused(SitlVehicleError):
    """A COMMAND_ACK with a result other than MAV_RESULT_ACCEPTED."""

    def __init__(self, command: int, result: int, what: str = ""):
        self.command, self.result = command, result
        super().__init__(f"command {command}{' (' + what + ')' if what else ''} refused: "
                         f"MAV_RESULT {result}")


@dataclass(frozen=True)
class VehicleState:
    """The latest of everything the session tracks; None until first heard."""

    t_s: float | None = None                 # vehicle time (time_boot_ms) of the newest stamp
    altitude_m: float | None = None          # above home (GLOBAL_POSITION_INT.relative_alt)
    altitude_amsl_m: float | None = None     # GLOBAL_POSITION_INT.alt
    lat_deg: float | None = None
    lon_deg: float | None = None
    airspeed_m_s: float | None = None        # VFR_HUD
    groundspeed_m_s: float | None = None
    climb_m_s: float | None = None
    throttle_pct: float | None = None
    roll_rad: float | None = None            # ATTITUDE
    pitch_rad: float | None = None
    energy_wh: float | None = None           # BATTERY_STATUS, or integrated V * I
    energy_source: str | None = None         # "battery_status" or "integrated"
    custom_mode: int | None = None           # autopilot HEARTBEAT
    base_mode: int | None = None
    armed: bool = False
    prearm_ok: bool = False                  # SYS_STATUS health has MAV_SYS_STATUS_PREARM_CHECK
    system_id: int | None = None

    @property
    def home_amsl_m(self) -> float | None:
        if self.altitude_amsl_m is None or self.altitude_m is None:
            return None
        return self.altitude_amsl_m - self.altitude_m


@dataclass(frozen=True)
class StatusText:
    t_s: float | None
    severity: int
    text: str


def _alive_always() -> str | None:
    return None


class GcsSession:
    """A ground station on one link: heartbeat, one reader thread, state, trace, commands.

    ``url``: a pymavlink connection string. ``alive``: returns None while the vehicle's process
    runs, else a sentence saying why not; waits check it and raise ``SitlVehicleError``.
    ``link_factory``: ``Link``'s signature, for tests. Call ``start()`` (opens the link, starts
    the thread) and ``close()``; also a context manager.
    """

    def __init__(self, url: str, *, heartbeat_hz: float = 1.0, trace_period_s: float = 0.1,
                 alive: Callable[[], str | None] = _alive_always,
                 link_factory: Callable[..., Link] = Link, name: str = "gcs"):
        if not 0.2 <= heartbeat_hz <= 10:
            raise ValueError(f"heartbeat_hz must be 0.2..10, got {heartbeat_hz}")
        if not trace_period_s > 0:
            raise ValueError(f"trace_period_s must be > 0, got {trace_period_s}")
        self.url = url
        self.name = name
        self.heartbeat_period_s = 1.0 / heartbeat_hz
        self.trace_period_s = trace_period_s
        self._alive = alive
        self._link_factory = link_factory
        self._link: Link | None = None
        self._lock = threading.Lock()
        self._send_lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._state = VehicleState()
        self._trace: list[VehicleState] = []
        self._texts: list[StatusText] = []
        self._acks: dict[int, tuple[int, int]] = {}       # command -> (result, serial)
        self._params: dict[str, tuple[float, int]] = {}   # name -> (value, serial)
        self._serial = 0
        self._clock = VehicleClock(reboot_jump_s=5.0)
        self._next_trace_s: float | None = None
        self._last_energy_t_s: float | None = None
        self._listeners: list[Callable] = []
        self._autopilot: int | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.messages_received = 0

    # ---- lifetime -------------------------------------------------------------------------
    def start(self, connect_backstop_s: float = 30.0) -> GcsSession:
        """Open the link (retrying while the vehicle is not listening yet) and start reading."""
        deadline = time.monotonic() + connect_backstop_s
        while True:
            try:
                self._link = self._link_factory(self.url, source_system=GCS_SYSTEM_ID,
                                                source_component=GCS_COMPONENT_ID)
                break
            except LinkError as e:
                why = self._alive()
                if why is not None:
                    raise SitlVehicleError(
                        f"{self.name}: cannot connect to {self.url}: {why}") from e
                if time.monotonic() > deadline:
                    raise VehicleTimeout(f"{self.name}: cannot connect to {self.url} within "
                                         f"{connect_backstop_s:.0f} s: {e}") from e
                time.sleep(0.5)
        self._thread = threading.Thread(target=self._run, name=f"{self.name}-reader",
                                        daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(5.0)
        if self._link is not None:
            self._link.close()
            self._link = None

    # ---- the reader thread ------------------------------------------------------------------
    def _run(self) -> None:
        next_hb = 0.0
        hb = encode_heartbeat(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0)
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                self.send(hb)
                next_hb = now + self.heartbeat_period_s
            msg = self._link.recv(min(next_hb, now + 0.05))
            if msg is None:
                continue
            try:
                self._dispatch(msg)
            except Exception:       # a malformed field must not end the only reader
                log.exception("%s: could not handle %s", self.name, msg.get_type())

    def _dispatch(self, msg) -> None:
        mtype = msg.get_type()
        src_comp = msg.get_srcComponent()
        with self._lock:
            self.messages_received += 1
            st = self._state
            if mtype == "HEARTBEAT":
                if (src_comp != AUTOPILOT_COMPONENT_ID or msg.type == MAV_TYPE_GCS
                        or msg.autopilot == MAV_AUTOPILOT_INVALID):
                    return
                if st.system_id is None:
                    log.info("%s: autopilot is system %d (autopilot type %d)", self.name,
                             msg.get_srcSystem(), msg.autopilot)
                self._autopilot = msg.autopilot
                st = replace(st, custom_mode=msg.custom_mode, base_mode=msg.base_mode,
                             armed=bool(msg.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
                             system_id=msg.get_srcSystem())
            elif st.system_id is not None and msg.get_srcSystem() != st.system_id:
                return
            boot_ms = getattr(msg, "time_boot_ms", None)
            if boot_ms is not None and src_comp == AUTOPILOT_COMPONENT_ID:
                st = replace(st, t_s=self._clock.update_boot_ms(boot_ms).t_s)
            st = self._update(st, mtype, msg)
            self._state = st
            self._record(st)
            for fn in self._listeners:
                fn(msg, st)
            self._changed.notify_all()

    def _update(self, st: VehicleState, mtype: str, msg) -> VehicleState:
        if mtype == "GLOBAL_POSITION_INT":
            return replace(st, altitude_m=msg.relative_alt * 1e-3,        # mm -> m
                           altitude_amsl_m=msg.alt * 1e-3, lat_deg=msg.lat * 1e-7,
                           lon_deg=msg.lon * 1e-7)                        # degE7 -> deg
        if mtype == "VFR_HUD":
            return replace(st, airspeed_m_s=msg.airspeed, groundspeed_m_s=msg.groundspeed,
                           climb_m_s=msg.climb, throttle_pct=float(msg.throttle))
        if mtype == "ATTITUDE":
            return replace(st, roll_rad=msg.roll, pitch_rad=msg.pitch)
        if mtype == "SYS_STATUS":
            st = replace(st, prearm_ok=bool(msg.onboard_control_sensors_health & PREARM_BIT))
            if st.energy_source != "battery_status" and msg.voltage_battery not in (0, 65535) \
                    and msg.current_battery >= 0:
                st = self._integrate(st, msg.voltage_battery * 1e-3,     # mV -> V
                                     msg.current_battery * 1e-2)          # cA -> A
            return st
        if mtype == "BATTERY_STATUS" and msg.id == 0 and msg.energy_consumed >= 0:
            return replace(st, energy_wh=msg.energy_consumed / 36.0,      # hJ -> Wh
                           energy_source="battery_status")
        if mtype == "STATUSTEXT":
            self._texts.append(StatusText(st.t_s, msg.severity, msg.text))
            log.info("%s: STATUSTEXT %s", self.name, msg.text)
        elif mtype == "COMMAND_ACK":
            self._serial += 1
            self._acks[msg.command] = (msg.result, self._serial)
        elif mtype == "PARAM_VALUE":
            self._serial += 1
            value = msg.param_value
            if self._autopilot == MAV_AUTOPILOT_PX4 and msg.param_type in INT_PARAM_TYPES:
                value = float(decode_bytewise(value, msg.param_type))
            self._params[msg.param_id] = (value, self._serial)
        return st

    def _integrate(self, st: VehicleState, voltage_v: float, current_a: float) -> VehicleState:
        """E += V I dt over vehicle time (W * s -> Wh), for autopilots that leave energy -1."""
        t = st.t_s
        if t is None:
            return st
        e = st.energy_wh or 0.0
        if self._last_energy_t_s is not None and 0 < t - self._last_energy_t_s < 5.0:
            e += voltage_v * current_a * (t - self._last_energy_t_s) / 3600.0
        self._last_energy_t_s = t
        return replace(st, energy_wh=e, energy_source="integrated")

    def _record(self, st: VehicleState) -> None:
        if st.t_s is None:
            return
        if self._next_trace_s is None or st.t_s >= self._next_trace_s \
                or st.t_s < self._next_trace_s - 10 * self.trace_period_s:
            self._trace.append(st)
            self._next_trace_s = st.t_s + self.trace_period_s

    # ---- state --------------------------------------------------------------------------------
    def state(self) -> VehicleState:
        with self._lock:
            return self._state

    def trace(self, since_t_s: float | None = None) -> list[VehicleState]:
        """A copy of the telemetry trace (one sample per ``trace_period_s`` of vehicle time)."""
        with self._lock:
            if since_t_s is None:
                return list(self._trace)
            return [s for s in self._trace if s.t_s >= since_t_s]

    def statustexts(self) -> list[StatusText]:
        with self._lock:
            return list(self._texts)

    def add_listener(self, fn: Callable) -> None:
        """Call ``fn(msg, state)`` in the reader thread for every message (keep it short)."""
        with self._lock:
            self._listeners.append(fn)

    @property
    def target_system(self) -> int:
        sysid = self.state().system_id
        if sysid is None:
            raise SitlVehicleError(f"{self.name}: no autopilot heartbeat heard yet on {self.url}")
        return sysid

    # ---- waiting ------------------------------------------------------------------------------
    def wait_until(self, predicate: Callable[[VehicleState], bool], vehicle_timeout_s: float,
                   wall_backstop_s: float, what: str = "a condition") -> VehicleState:
        """Block until ``predicate(state)`` holds; the state that satisfied it.

        Raises ``VehicleTimeout`` after ``vehicle_timeout_s`` of vehicle time (counted from
        the first stamp seen during the wait) or ``wall_backstop_s`` of wall time, whichever
        comes first, and ``SitlVehicleError`` if the vehicle's process ends.
        """
        wall_deadline = time.monotonic() + wall_backstop_s
        t0_s = None
        with self._lock:
            while True:
                st = self._state
                if predicate(st):
                    return st
                if t0_s is None:
                    t0_s = st.t_s
                elif st.t_s is not None and st.t_s - t0_s > vehicle_timeout_s:
                    raise VehicleTimeout(self._timeout_text(
                        what, f"{vehicle_timeout_s:.0f} s of vehicle time"))
                if time.monotonic() > wall_deadline:
                    raise VehicleTimeout(self._timeout_text(
                        what, f"a {wall_backstop_s:.0f} s wall-clock backstop"))
                why = self._alive()
                if why is not None:
                    raise SitlVehicleError(f"{self.name}: {why} while waiting for {what}")
                self._changed.wait(0.1)

    def wait_vehicle_s(self, duration_s: float, wall_backstop_s: float) -> VehicleState:
        """Let ``duration_s`` of vehicle time pass."""
        t0 = self.wait_until(lambda s: s.t_s is not None, 30.0, wall_backstop_s,
                             "a timestamped message").t_s
        return self.wait_until(lambda s: s.t_s >= t0 + duration_s, duration_s + 5.0,
                               wall_backstop_s, f"{duration_s:.0f} s of vehicle time")

    def _timeout_text(self, what: str, limit: str) -> str:
        texts = "; ".join(t.text for t in self._texts[-3:]) or "none"
        return f"{self.name}: no {what} within {limit} (last STATUSTEXTs: {texts})"

    # ---- sending ------------------------------------------------------------------------------
    def send(self, msg) -> bool:
        with self._send_lock:
            link = self._link
            return link is not None and link.send(msg)

    def _ack_serial(self, command: int) -> int:
        with self._lock:
            return self._acks.get(command, (None, 0))[1]

    def _wait_ack(self, command: int, after_serial: int, vehicle_timeout_s: float,
                  wall_backstop_s: float, what: str) -> int:
        self.wait_until(lambda s: self._acks.get(command, (None, 0))[1] > after_serial,
                        vehicle_timeout_s, wall_backstop_s, f"COMMAND_ACK for {what}")
        with self._lock:
            return self._acks[command][0]

    def command_long(self, command: int, params: Sequence[float] = (), *, wait_ack: bool = True,
                     timeout_s: float = 3.0, retries: int = 3, check: bool = True,
                     what: str = "") -> int | None:
        """Send COMMAND_LONG to the autopilot; the ACK's MAV_RESULT (None if not waited for).

        Resent (confirmation + 1) when no ACK comes within ``timeout_s`` of vehicle time (wall
        backstop 3 x that + 2 s). ``check``: raise ``CommandRefused`` unless ACCEPTED.
        """
        what = what or str(command)
        for attempt in range(retries + 1 if wait_ack else 1):
            serial = self._ack_serial(command)
            self.send(encode_command_long(self.target_system, AUTOPILOT_COMPONENT_ID, command,
                                          params, confirmation=attempt))
            if not wait_ack:
                return None
            try:
                result = self._wait_ack(command, serial, timeout_s, 3 * timeout_s + 2, what)
            except VehicleTimeout:
                if attempt == retries:
                    raise
                continue
            if check and result != MAV_RESULT_ACCEPTED:
                raise CommandRefused(command, result, what)
            return result
        return None

    def command_int(self, command: int, frame: int, params: Sequence[float] = (0, 0, 0, 0),
                    x: int = 0, y: int = 0, z: float = 0.0, *, timeout_s: float = 3.0,
                    check: bool = True, what: str = "") -> int:
        """Send COMMAND_INT (x, y in degE7 or as the command says, z in ``frame``'s unit)."""
        p = [float(v) for v in params] + [0.0] * (4 - len(params))
        serial = self._ack_serial(command)
        self.send(mavlink.MAVLink_command_int_message(
            self.target_system, AUTOPILOT_COMPONENT_ID, frame, command, 0, 0, *p[:4],
            int(x), int(y), float(z)))
        result = self._wait_ack(command, serial, timeout_s, 3 * timeout_s + 2, what or
                                str(command))
        if check and result != MAV_RESULT_ACCEPTED:
            raise CommandRefused(command, result, what)
        return result

    def set_message_interval(self, msg_id: int, rate_hz: float | None) -> None:
        """Ask for ``msg_id`` at ``rate_hz`` of vehicle time (None: off); not waited for."""
        self.send(encode_set_message_interval(self.target_system, AUTOPILOT_COMPONENT_ID, msg_id,
                                              rate_hz))

    def set_param(self, name: str, value: float, *, timeout_s: float = 5.0,
                  retries: int = 4, tolerance: float = 1e-4) -> float:
        """PARAM_SET (as REAL32) and wait for the PARAM_VALUE that shows it; the value set."""
        if len(name.encode()) > 16:
            raise ValueError(f"parameter names have at most 16 bytes, got {name!r}")
        for _attempt in range(retries + 1):
            with self._lock:
                serial = self._params.get(name, (None, 0))[1]
            self.send(mavlink.MAVLink_param_set_message(
                self.target_system, AUTOPILOT_COMPONENT_ID, name.encode(), float(value),
                mavlink.MAV_PARAM_TYPE_REAL32))
            try:
                self.wait_until(lambda s, n=serial: self._params.get(name, (None, 0))[1] > n,
                                timeout_s, 3 * timeout_s + 2, f"PARAM_VALUE {name}")
            except VehicleTimeout:
                continue
            got = self.param(name)
            if got is not None and math.isclose(got, value, rel_tol=tolerance, abs_tol=tolerance):
                log.info("%s: %s = %g", self.name, name, got)
                return got
        raise SitlVehicleError(f"{self.name}: could not set {name} to {value:g} "
                               f"(last value {self.param(name)})")

    def get_param(self, name: str, *, timeout_s: float = 5.0, retries: int = 3) -> float:
        """PARAM_REQUEST_READ by name; the value."""
        for _attempt in range(retries + 1):
            with self._lock:
                serial = self._params.get(name, (None, 0))[1]
            self.send(mavlink.MAVLink_param_request_read_message(
                self.target_system, AUTOPILOT_COMPONENT_ID, name.encode(), -1))
            try:
                self.wait_until(lambda s, n=serial: self._params.get(name, (None, 0))[1] > n,
                                timeout_s, 3 * timeout_s + 2, f"PARAM_VALUE {name}")
                return self.param(name)
            except VehicleTimeout:
                continue
        raise VehicleTimeout(f"{self.name}: no PARAM_VALUE for {name}")

    def param(self, name: str) -> float | None:
        """The last PARAM_VALUE heard for ``name``."""
        with self._lock:
            return self._params.get(name, (None, 0))[0]

    def set_mode(self, custom_mode: int, *, command_params: Sequence[float] | None = None,
                 vehicle_timeout_s: float = 20.0, wall_backstop_s: float = 60.0) -> None:
        """MAV_CMD_DO_SET_MODE until the autopilot's HEARTBEAT shows ``custom_mode``.

        ``command_params``: the command's params (default: base 1 = custom mode enabled,
        ``custom_mode``); PX4 takes (1, main mode, sub mode). The ACK can come before the
        heartbeat shows the mode, so only the heartbeat counts; resent with a backoff of
        1, 2, 4 ... s of vehicle time.
        """
        params = command_params or (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode)
        wall_deadline = time.monotonic() + wall_backstop_s
        t_start = self.wait_until(lambda s: s.t_s is not None, 30, wall_backstop_s,
                                  "a timestamped message").t_s
        backoff_s = 1.0
        while True:
            try:
                result = self.command_long(MAV_CMD_DO_SET_MODE, params, check=False, retries=0,
                                           what=f"set mode {custom_mode}")
            except VehicleTimeout:
                result = None        # no ACK: the heartbeat decides
            if result != MAV_RESULT_ACCEPTED:
                log.info("%s: mode %d: ACK result %s", self.name, custom_mode, result)
            try:
                self.wait_until(lambda s: s.custom_mode == custom_mode, backoff_s,
                                max(1.0, wall_deadline - time.monotonic()),
                                f"HEARTBEAT in mode {custom_mode}")
                return
            except VehicleTimeout:
                st = self.state()
                if (st.t_s or 0) - t_start > vehicle_timeout_s or \
                        time.monotonic() > wall_deadline:
                    raise VehicleTimeout(self._timeout_text(
                        f"HEARTBEAT in mode {custom_mode} (now {st.custom_mode}, last ACK "
                        f"{result})", f"{vehicle_timeout_s:.0f} s of vehicle time")) from None
                backoff_s = min(2 * backoff_s, 8.0)
