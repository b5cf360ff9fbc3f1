"""What the daemon knows of its own aircraft, from telemetry: pure (no I/O, no clock).

``VehicleState`` is fed decoded telemetry (``bridge.codec`` values) on the daemon's vehicle
timeline and answers what the planner and the speed and height loops need:

- ``sample_at(t)``: the planner's UAV state (north, east in the vehicle's local frame; speed;
  course) at or before ``t``. The local frame is the vehicle's: LOCAL_POSITION_NED about its
  EKF origin. A vehicle that sends none gets ``LOCAL_GRACE_S`` of vehicle time (its stream
  may simply not have started) and then GLOBAL_POSITION_INT mapped about the vehicle's own
  origin (GPS_GLOBAL_ORIGIN, else HOME_POSITION), or about the configured origin when it
  gives neither (said once, through ``notes``). Should LOCAL_POSITION_NED start later, it
  takes over (the history is cleared: two frames never mix).
- The speed is the measured airspeed (VFR_HUD) while it is fresh, else the ground speed: the
  paper's V is the speed through the air; the course is that of the ground velocity.
- ``height_m``: above home (GLOBAL_POSITION_INT.relative_alt, else -z of LOCAL_POSITION_NED,
  whose origin is home's in the autopilots here), the camera's height over flat ground.
- ``climb_m_s`` and ``roll_rad``: for the daemon's own speed and height loops (PX4).

Messages without a stamp (VFR_HUD) are stamped by the caller with its newest vehicle time.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from bridge.fields import GeoOrigin

LOCAL_GRACE_S = 3.0          # vehicle seconds of GLOBAL_POSITION_INT before giving up on local
FRESH_S = 1.0                # a VFR_HUD, height or attitude older than this is not used
HISTORY = 32                 # position samples kept (3 s at 10 Hz)


@dataclass(frozen=True)
class UavSample:
    t_s: float
    north_m: float
    east_m: float
    speed_m_s: float
    course_rad: float

    def as_array(self) -> np.ndarray:
        """(4,) = (north_m, east_m, speed_m_s, heading_rad), the planner's UAV state."""
        return np.array([self.north_m, self.east_m, self.speed_m_s, self.course_rad])


class VehicleState:
    def __init__(self, configured_origin: GeoOrigin):
        self.configured_origin = configured_origin
        self.vehicle_origin = None                        # from GPS_GLOBAL_ORIGIN
        self.home = None                                  # from HOME_POSITION
        self.source: str | None = None                    # "local" | "global"
        self.notes: list[str] = []                        # lines for the log, each said once
        self._samples: deque = deque(maxlen=HISTORY)
        self._first_global_s: float | None = None
        self._airspeed: tuple[float, float] | None = None     # (t_s, m/s)
        self._height: tuple[float, float] | None = None       # (t_s, m above home)
        self._climb: tuple[float, float] | None = None
        self._roll: tuple[float, float] | None = None
        self._origin_said = False
        self._ground_said = False
        self.energy_wh: float | None = None               # the battery's own count, if any
        self.power_w: float | None = None                 # its voltage x current, if given

    def clear(self) -> None:
        """A reboot: the vehicle's samples are of another timeline."""
        self._samples.clear()
        self._airspeed = self._height = self._climb = self._roll = None

    # ---- feeding ------------------------------------------------------------------------
    def on_local(self, t_s: float, lpn) -> None:
        if self.source != "local":
            if self.source == "global":
                self.notes.append(f"t={t_s:.2f} s: LOCAL_POSITION_NED arrived: planning in "
                                  f"the vehicle's local frame from now on")
            self.source = "local"
            self._samples.clear()
        self._add(t_s, lpn.north_m, lpn.east_m, lpn.vn_m_s, lpn.ve_m_s)
        if self._height is None or t_s - self._height[0] > FRESH_S:
            self._height = (t_s, -lpn.down_m)              # z down -> height up
        self._climb = (t_s, -lpn.vd_m_s)

    def on_global(self, t_s: float, gpi) -> None:
        self._height = (t_s, gpi.relative_alt_m)
        if self.source == "local":
            return
        if self._first_global_s is None:
            self._first_global_s = t_s
        if self.source is None and t_s - self._first_global_s < LOCAL_GRACE_S:
            return                                          # LOCAL_POSITION_NED may come
        origin = self._origin_for_global(t_s)
        north, east, _ = origin.to_ned(gpi.lat_deg, gpi.lon_deg, gpi.alt_amsl_m)
        self.source = "global"
        self._add(t_s, north, east, gpi.vn_m_s, gpi.ve_m_s)
        if self._climb is None or t_s - self._climb[0] > FRESH_S:
            self._climb = (t_s, -gpi.vd_m_s)

    def on_vfr_hud(self, t_s: float, hud) -> None:
        self._airspeed = (t_s, hud.airspeed_m_s)
        self._climb = (t_s, hud.climb_m_s)

    def on_attitude(self, t_s: float, att) -> None:
        self._roll = (t_s, att.roll_rad)

    def on_battery(self, battery) -> None:
        if battery.energy_consumed_wh is not None:
            self.energy_wh = battery.energy_consumed_wh
        if battery.voltage_v is not None and battery.current_a is not None:
            self.power_w = battery.voltage_v * battery.current_a              # P = U I

    def on_origin(self, origin) -> None:
        self.vehicle_origin = origin

    def on_home(self, home) -> None:
        self.home = home

    def _origin_for_global(self, t_s: float):
        from_vehicle = self.vehicle_origin or self.home
        if from_vehicle is not None:
            o = GeoOrigin(from_vehicle.lat_deg, from_vehicle.lon_deg, from_vehicle.alt_amsl_m)
            what = "GPS_GLOBAL_ORIGIN" if self.vehicle_origin is not None else "HOME_POSITION"
        else:
            o, what = self.configured_origin, "the configured origin"
        if not self._origin_said:
            self._origin_said = True
            self.notes.append(
                f"t={t_s:.2f} s: no LOCAL_POSITION_NED from the vehicle: GLOBAL_POSITION_INT "
                f"about {what} ({o.lat_deg:.6f}, {o.lon_deg:.6f}), which must be the origin "
                f"of the camera's local frame")
        return o

    def _add(self, t_s, north_m, east_m, vn_m_s, ve_m_s) -> None:
        course = math.atan2(ve_m_s, vn_m_s)
        speed = math.hypot(vn_m_s, ve_m_s)
        if self._airspeed is not None and t_s - self._airspeed[0] <= FRESH_S:
            speed = self._airspeed[1]
        self._samples.append(UavSample(t_s, north_m, east_m, speed, course))

    # ---- answers ------------------------------------------------------------------------
    @property
    def latest(self) -> UavSample | None:
        return self._samples[-1] if self._samples else None

    def sample_at(self, t_s: float) -> UavSample | None:
        """The sample at ``t_s``, else the latest before it, else None."""
        best = None
        for s in self._samples:
            if s.t_s <= t_s + 1e-6 and (best is None or s.t_s > best.t_s):
                best = s
        return best

    def _fresh(self, item, t_s: float) -> float | None:
        return item[1] if item is not None and t_s - item[0] <= FRESH_S else None

    def height_m(self, t_s: float) -> float | None:
        return self._fresh(self._height, t_s)

    def airspeed_m_s(self, t_s: float) -> float | None:
        return self._fresh(self._airspeed, t_s)

    def airspeed_or_ground_m_s(self, t_s: float) -> float | None:
        """The measured airspeed, or without one the ground speed (equal in still air), said
        once: PX4 sends NaN airspeed once its airspeed check fails the sensor, and a speed
        loop that stopped then would stop the setpoints, and OFFBOARD with them."""
        airspeed = self.airspeed_m_s(t_s)
        s = self.latest
        if airspeed is not None or s is None or t_s - s.t_s > FRESH_S:
            return airspeed
        if not self._ground_said:
            self._ground_said = True
            self.notes.append(f"t={t_s:.2f} s: no airspeed from the vehicle: its speed loop "
                              "runs on the ground speed")
        return s.speed_m_s

    def climb_m_s(self, t_s: float) -> float | None:
        return self._fresh(self._climb, t_s)

    def roll_rad(self, t_s: float) -> float | None:
        return self._fresh(self._roll, t_s)
