"""What the daemon knows of its own aircraft, from telemetry: pure (no I/O, no clock).

``VehicleState`` is fed decoded telemetry (``bridge.codec`` values) on the daemon's vehicle
timeline and answers what the planner and the speed and height loops need:

- ``sample_at(t)``: the planner's UAV state (north, east in the vehicle's local frame; speed;
  course) at or before ``t``, from the position source in use (``source``), and None if that
  sample is older than the position limit (``guidance.freshness``: a stale position is never
  extrapolated). The local frame is the vehicle's: LOCAL_POSITION_NED about its EKF origin.
  GLOBAL_POSITION_INT is kept too, mapped about the vehicle's own origin (GPS_GLOBAL_ORIGIN,
  else HOME_POSITION, else the configured one), in a history of its own (two frames never
  mix), and takes over while LOCAL_POSITION_NED is stale: at once if the vehicle has sent
  local positions, after ``LOCAL_GRACE_S`` of vehicle time if it never has (its stream may
  simply not have started). Fresh local positions take over again. With neither fresh the
  source is None: the daemon stops commanding (``position_lost``).
- ``check(now)``: the freshness rule at vehicle time ``now``: every change said once, through
  ``notes`` (the daemon logs them), and counted (``freshness.went_stale``).
- The speed is the measured airspeed (VFR_HUD) while it is fresh, else the ground speed: the
  paper's V is the speed through the air; the course is that of the ground velocity.
- ``height_m``: above home (GLOBAL_POSITION_INT.relative_alt, else -z of LOCAL_POSITION_NED,
  whose origin is home's in the autopilots here), the camera's height over flat ground.
- ``climb_m_s`` and ``roll_rad``: for the daemon's own speed and height loops (PX4); the roll
  while ATTITUDE is fresh (no substitute).

Messages without a stamp (VFR_HUD) are stamped by the caller with its newest vehicle time.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from bridge.fields import GeoOrigin
from guidance.freshness import Change, Freshness, MaxAges
from guidance.wind_estimate import WindEstimate

LOCAL_GRACE_S = 3.0          # vehicle seconds of GLOBAL_POSITION_INT before giving up on local
FRESH_S = 1.0                # a height or climb older than this is not used
HISTORY = 32                 # position samples kept per source (3 s at 10 Hz)
FEEDS = ("LOCAL_POSITION_NED", "GLOBAL_POSITION_INT", "ATTITUDE", "VFR_HUD", "GPS_GLOBAL_ORIGIN",
         "HOME_POSITION", "BATTERY_STATUS", "WIND")         # the messages ``feed`` takes
SOURCE_INPUT = {"local": "local_position", "global": "global_position"}
WIRE_NAME = {"local_position": "LOCAL_POSITION_NED", "global_position": "GLOBAL_POSITION_INT",
             "attitude": "ATTITUDE", "airspeed": "VFR_HUD", "camera": "camera frame"}


class Note(str):
    """A line for the daemon's log; ``warning`` when an input is lost or stood in for."""

    warning = False

    @classmethod
    def warn(cls, text: str) -> Note:
        n = cls(text)
        n.warning = True
        return n


@dataclass(frozen=True)
class UavSample:
    t_s: float
    north_m: float
    east_m: float
    speed_m_s: float
    course_rad: float
    ground_ne_m_s: tuple[float, float] = (0.0, 0.0)     # the velocity over the ground

    def as_array(self) -> np.ndarray:
        """(4,) = (north_m, east_m, speed_m_s, heading_rad), the planner's UAV state."""
        return np.array([self.north_m, self.east_m, self.speed_m_s, self.course_rad])


class VehicleState:
    def __init__(self, configured_origin: GeoOrigin, max_ages: MaxAges | None = None,
                 wind_triangle: bool = False):
        self.configured_origin = configured_origin
        self.max_ages = max_ages = max_ages or MaxAges()
        self.freshness = Freshness(max_ages)
        self.vehicle_origin = None                        # from GPS_GLOBAL_ORIGIN
        self.home = None                                  # from HOME_POSITION
        self.source: str | None = None                    # "local" | "global" | None
        self.notes: list[Note] = []                       # lines for the log, each said once
        self.old_frames = 0                               # camera frames too old to use
        self._history = {"local": deque(maxlen=HISTORY), "global": deque(maxlen=HISTORY)}
        self._had_source = False                          # a source since the (re)boot
        self._local_seen = False
        self._local_used = False
        self._global_about: GeoOrigin | None = None       # the origin of the global history
        self._first_global_s: float | None = None
        self._airspeed: tuple[float, float] | None = None     # (t_s, m/s)
        self._height: tuple[float, float] | None = None       # (t_s, m above home)
        self._climb: tuple[float, float] | None = None
        self._roll: tuple[float, float] | None = None
        self._yaw: tuple[float, float] | None = None
        self.wind = WindEstimate(wind_triangle)           # WIND, else the triangle if asked
        self._ground_said = False
        self.energy_wh: float | None = None               # the battery's own count, if any
        self.power_w: float | None = None                 # its voltage x current, if given

    def clear(self) -> None:
        """A reboot: the vehicle's samples are of another timeline."""
        for h in self._history.values():
            h.clear()
        self.source, self._had_source = None, False
        self.freshness.clear()
        self._airspeed = self._height = self._climb = self._roll = self._yaw = None

    # ---- feeding ------------------------------------------------------------------------
    def feed(self, mtype: str, value, t_s: float | None) -> None:
        """A decoded message of one of ``FEEDS`` at timeline time ``t_s`` (its own stamp, or
        the newest one for a message without; an unstamped VFR_HUD before any is dropped)."""
        if mtype == "WIND":
            if t_s is not None:
                self.wind.on_wind_message(t_s, value.from_deg, value.speed_m_s)
        elif mtype in ("GPS_GLOBAL_ORIGIN", "HOME_POSITION", "BATTERY_STATUS"):
            {"GPS_GLOBAL_ORIGIN": self.on_origin, "HOME_POSITION": self.on_home,
             "BATTERY_STATUS": self.on_battery}[mtype](value)
        elif t_s is not None:
            {"LOCAL_POSITION_NED": self.on_local, "GLOBAL_POSITION_INT": self.on_global,
             "ATTITUDE": self.on_attitude, "VFR_HUD": self.on_vfr_hud}[mtype](t_s, value)

    def on_local(self, t_s: float, lpn) -> None:
        self._local_seen = True
        self._add("local", t_s, lpn.north_m, lpn.east_m, lpn.vn_m_s, lpn.ve_m_s)
        if self._height is None or t_s - self._height[0] > FRESH_S:
            self._height = (t_s, -lpn.down_m)              # z down -> height up
        self._climb = (t_s, -lpn.vd_m_s)
        self._choose_source(t_s)

    def on_global(self, t_s: float, gpi) -> None:
        self._height = (t_s, gpi.relative_alt_m)
        if self._first_global_s is None:
            self._first_global_s = t_s
        origin, _ = self._origin_for_global()
        if origin != self._global_about:                  # another frame: start it afresh
            self._history["global"].clear()
            self._global_about = origin
        north, east, _ = origin.to_ned(gpi.lat_deg, gpi.lon_deg, gpi.alt_amsl_m)
        self._add("global", t_s, north, east, gpi.vn_m_s, gpi.ve_m_s)
        if self.source != "local" and (self._climb is None
                                       or t_s - self._climb[0] > FRESH_S):
            self._climb = (t_s, -gpi.vd_m_s)
        self._choose_source(t_s)

    def on_vfr_hud(self, t_s: float, hud) -> None:
        self._airspeed = (t_s, hud.airspeed_m_s)
        self._climb = (t_s, hud.climb_m_s)
        self.freshness.heard("airspeed", t_s)

    def on_attitude(self, t_s: float, att) -> None:
        self._roll = (t_s, att.roll_rad)
        self._yaw = (t_s, att.yaw_rad)
        self.freshness.heard("attitude", t_s)

    def take_frame(self, t_s: float, now_s: float) -> bool:
        """A complete camera frame at ``t_s``: False (counted) if it is older than the camera
        limit at ``now_s``, not to be used."""
        if now_s - t_s > self.max_ages.camera_s:
            self.old_frames += 1
            if self.old_frames <= 3 or self.old_frames % 100 == 0:
                self.notes.append(Note(
                    f"t={now_s:.2f} s: a camera frame {now_s - t_s:.1f} s old (limit "
                    f"{self.max_ages.camera_s:g} s) not used ({self.old_frames} so far)"))
            return False
        self.freshness.heard("camera", t_s)
        return True

    def on_battery(self, battery) -> None:
        if battery.energy_consumed_wh is not None:
            self.energy_wh = battery.energy_consumed_wh
        if battery.voltage_v is not None and battery.current_a is not None:
            self.power_w = battery.voltage_v * battery.current_a              # P = U I

    def on_origin(self, origin) -> None:
        self.vehicle_origin = origin

    def on_home(self, home) -> None:
        self.home = home

    def geo_origin(self) -> GeoOrigin:
        """The origin of the local frame: the vehicle's (GPS_GLOBAL_ORIGIN, else HOME_POSITION),
        else the configured one."""
        return self._origin_for_global()[0]

    def _origin_for_global(self) -> tuple[GeoOrigin, str]:
        from_vehicle = self.vehicle_origin or self.home
        if from_vehicle is not None:
            o = GeoOrigin(from_vehicle.lat_deg, from_vehicle.lon_deg, from_vehicle.alt_amsl_m)
            what = "GPS_GLOBAL_ORIGIN" if self.vehicle_origin is not None else "HOME_POSITION"
        else:
            o, what = self.configured_origin, "the configured origin"
        return o, what

    def _add(self, source, t_s, north_m, east_m, vn_m_s, ve_m_s) -> None:
        course = math.atan2(ve_m_s, vn_m_s)
        speed = math.hypot(vn_m_s, ve_m_s)
        if self._airspeed is not None and t_s - self._airspeed[0] <= self.max_ages.airspeed_s:
            speed = self._airspeed[1]
        self._history[source].append(UavSample(t_s, north_m, east_m, speed, course,
                                               (vn_m_s, ve_m_s)))
        self.freshness.heard(SOURCE_INPUT[source], t_s)
        if source == (self.source or source):
            self.wind.add(t_s, (vn_m_s, ve_m_s), self.airspeed_m_s(t_s),
                          self._fresh(self._yaw, t_s, self.max_ages.attitude_s))

    # ---- the freshness rule -------------------------------------------------------------
    @property
    def position_lost(self) -> bool:
        """A position source was in use since the (re)boot and none is fresh now."""
        return self._had_source and self.source is None

    def check(self, now_s: float) -> None:
        """The freshness rule at vehicle time ``now_s``: each input's change said once, and
        the position source chosen again."""
        for c in self.freshness.check(now_s):
            if c.name not in SOURCE_INPUT.values():          # the source's notes are its own
                self.notes.append(self._change_note(now_s, c))
            if c.name == "airspeed":
                self._ground_said = c.stale                  # said here: not again below
        self._choose_source(now_s)

    def _change_note(self, now_s: float, c: Change) -> Note:
        what = WIRE_NAME[c.name]
        if not c.stale:
            return Note(f"t={now_s:.2f} s: {what} again")
        instead = {"attitude": "no substitute: its roll is not used",
                   "airspeed": "the ground speed stands in for the airspeed",
                   "camera": "no substitute: the tracks are predicted"}[c.name]
        return Note.warn(f"t={now_s:.2f} s: {what} is {c.age_s:.1f} s old (limit "
                         f"{self.max_ages.of(c.name):g} s of vehicle time): {instead}")

    def _choose_source(self, t_s: float) -> None:
        """LOCAL_POSITION_NED while fresh, else GLOBAL_POSITION_INT while fresh (at once once
        local positions were seen, after the grace otherwise), else none."""
        f = self.freshness
        if f.fresh("local_position", t_s):
            new = "local"
        elif f.fresh("global_position", t_s) and self._global_about is not None and (
                self._local_seen or t_s - self._first_global_s >= LOCAL_GRACE_S):
            new = "global"
        else:
            new = None
        if new == self.source:
            return
        old, self.source = self.source, new
        note = self._source_note(t_s, old, new)
        if note is not None:
            self.notes.append(note)
        if new is None:
            self.freshness.went_stale["position"] += self._had_source
        self._had_source = self._had_source or new is not None

    def _source_note(self, t_s: float, old: str | None, new: str | None) -> Note | None:
        f, lim = self.freshness, self.max_ages.position_s
        if new == "local":
            again, self._local_used = self._local_used, True
            return None if old is None and not self._had_source else Note(
                f"t={t_s:.2f} s: LOCAL_POSITION_NED {'again' if again else 'arrived'}: "
                f"planning in the vehicle's local frame from now on")
        if new == "global":
            o, what = self._origin_for_global()
            last = f.last_s("local_position")           # None: not heard since a reboot
            why = ("no LOCAL_POSITION_NED from the vehicle" if not self._local_seen else
                   "no LOCAL_POSITION_NED since the reboot" if last is None else
                   f"LOCAL_POSITION_NED is {t_s - last:.1f} s old (limit {lim:g} s of "
                   f"vehicle time)")
            return Note.warn(
                f"t={t_s:.2f} s: {why}: GLOBAL_POSITION_INT about {what} ({o.lat_deg:.6f}, "
                f"{o.lon_deg:.6f}), which must be the origin of the camera's local frame")
        if not self._had_source:
            return None
        ages = ", ".join(f"{WIRE_NAME[n]} {t_s - f.last_s(n):.1f} s" for n in SOURCE_INPUT.values()
                         if f.last_s(n) is not None)
        return Note.warn(f"t={t_s:.2f} s: no fresh position (limit {lim:g} s of vehicle time; "
                         f"{ages or 'none'} old): stopped commanding")

    # ---- answers ------------------------------------------------------------------------
    @property
    def latest(self) -> UavSample | None:
        """The newest sample of the source in use."""
        h = self._history.get(self.source)
        return h[-1] if h else None

    def sample_at(self, t_s: float) -> UavSample | None:
        """The source's sample at ``t_s``, else the latest before it; None if there is none
        or it is older than the position limit."""
        best = None
        for s in self._history.get(self.source, ()):
            if s.t_s <= t_s + 1e-6 and (best is None or s.t_s > best.t_s):
                best = s
        if best is None or t_s - best.t_s > self.max_ages.position_s + 1e-9:
            return None
        return best

    @staticmethod
    def _fresh(item, t_s: float, max_age_s: float = FRESH_S) -> float | None:
        return item[1] if item is not None and t_s - item[0] <= max_age_s else None

    def height_m(self, t_s: float) -> float | None:
        return self._fresh(self._height, t_s)

    def airspeed_m_s(self, t_s: float) -> float | None:
        return self._fresh(self._airspeed, t_s, self.max_ages.airspeed_s)

    def airspeed_or_ground_m_s(self, t_s: float) -> float | None:
        """The measured airspeed, or without one the ground speed (equal in still air), said
        once: PX4 sends NaN airspeed once its airspeed check fails the sensor, and a speed
        loop that stopped then would stop the setpoints, and OFFBOARD with them."""
        airspeed = self.airspeed_m_s(t_s)
        s = self.latest
        if airspeed is not None or s is None or t_s - s.t_s > self.max_ages.position_s:
            return airspeed
        if not self._ground_said:
            self._ground_said = True
            self.notes.append(Note.warn(f"t={t_s:.2f} s: no airspeed from the vehicle: its "
                                        "speed loop runs on the ground speed"))
        return s.speed_m_s

    def plan_input(self, sample: UavSample, t_s: float, wind_aware: bool):
        """(uav (4,), wind (2,) or None) to plan from at ``t_s``: the sample's state, and with
        ``wind_aware`` and a wind known (``WindEstimate``) the air heading of its ground
        velocity less the wind, ``atan2(v_e - w_e, v_n - w_n)``, and that wind."""
        uav = sample.as_array()
        wind = self.wind.wind_ne_m_s(t_s)[0] if wind_aware else None
        if wind is not None:
            air_n, air_e = sample.ground_ne_m_s[0] - wind[0], sample.ground_ne_m_s[1] - wind[1]
            uav[3] = math.atan2(air_e, air_n)
        return uav, wind

    def flight_row(self, t_s: float, **commanded) -> dict:
        """The record's flight sample at ``t_s``: what the daemon ``commanded`` then (its
        keywords, first) and what the vehicle measured, with the wind it gave (or the
        estimate) and the estimate's own value."""
        wind, source = self.wind.wind_ne_m_s(t_s)
        est = self.wind.estimate()
        return {"t_s": t_s, **commanded, "roll_rad": self.roll_rad(t_s),
                "airspeed_m_s": self.airspeed_m_s(t_s), "height_m": self.height_m(t_s),
                "energy_wh": self.energy_wh, "power_w": self.power_w,
                "wind_ne_m_s": None if wind is None else wind.tolist(), "wind_source": source,
                "wind_estimate_ne_m_s": None if est is None else est.tolist()}

    def climb_m_s(self, t_s: float) -> float | None:
        return self._fresh(self._climb, t_s)

    def roll_rad(self, t_s: float) -> float | None:
        return self._fresh(self._roll, t_s, self.max_ages.attitude_s)
