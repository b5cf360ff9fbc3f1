"""The daemon's wind: the vehicle's WIND message where it sends one, else its own estimate.

ArduPlane estimates the wind in its EKF and sends it as WIND (ardupilotmega 168: where it
comes FROM and its speed; ``guidance.models.wind`` turns that into the vector ``w`` it blows
towards). A vehicle without one (PX4 sends no WIND) gets the wind triangle, filtered:

    w = v_ground - V_air (cos(psi), sin(psi)),

from the position's ground velocity, VFR_HUD's airspeed and ATTITUDE's yaw ``psi`` (the air
heading while the turn is coordinated), averaged by a first-order filter of ``TAU_S`` (20 s)
of vehicle time, so a gust's few seconds pass and a steady wind stays; it is given only after
``SETTLE_S`` (10 s) of samples. ``WIND`` is used while it is at most ``FRESH_S`` (3 s) old.

The triangle is planned with only when asked (``daemon.wind_triangle: true``): it needs the
true airspeed and a coordinated turn, and real autopilots give neither reliably. In still air
ArduPlane SITL's VFR_HUD airspeed (an equivalent airspeed) and its skid make it 1.6 m/s, and
PX4's SIH airplane, whose airspeed reads 9-10 m/s at a 13-17 m/s ground speed, made it 5-7
m/s: planning with that phantom wind, PX4 left its altitude by 45 m (the autopilot test).
It is computed and recorded either way (``estimate``).
Pure: samples in, a vector out; no clock, no I/O.
"""

from __future__ import annotations

import math

import numpy as np

from guidance.models.wind import wind_ne_m_s

TAU_S = 20.0
SETTLE_S = 10.0
FRESH_S = 3.0
MAX_GAP_S = 2.0               # samples further apart restart the settling


class WindEstimate:
    def __init__(self, use_triangle: bool = False):
        self.use_triangle = use_triangle
        self._msg: tuple[float, np.ndarray] | None = None   # (t_s, w) from WIND
        self._w = np.zeros(2)                               # the filtered triangle
        self._last_t: float | None = None
        self._settled_s = 0.0
        self.samples = 0

    def on_wind_message(self, t_s: float, from_deg: float, speed_m_s: float) -> None:
        self._msg = (t_s, wind_ne_m_s(speed_m_s, math.radians(from_deg)))

    def add(self, t_s: float, ground_ne_m_s, airspeed_m_s: float | None,
            yaw_rad: float | None) -> None:
        """One triangle at ``t_s``: the ground velocity (2,), the airspeed and yaw then (None:
        unknown, no sample)."""
        if airspeed_m_s is None or yaw_rad is None:
            return
        raw = np.asarray(ground_ne_m_s, float) - airspeed_m_s * np.array(
            [math.cos(yaw_rad), math.sin(yaw_rad)])                 # v_g - V (cos, sin)
        dt = None if self._last_t is None else t_s - self._last_t
        if dt == 0.0:
            return                                                  # the same instant again
        if dt is None or not 0.0 < dt <= MAX_GAP_S:
            self._w, self._settled_s = raw, 0.0                     # start (again) from it
            self._last_t = t_s
            return
        a = 1.0 - math.exp(-dt / TAU_S)
        self._w = self._w + a * (raw - self._w)                    # w += a (raw - w)
        self._settled_s += dt
        self._last_t = t_s
        self.samples += 1

    def wind_ne_m_s(self, t_s: float) -> tuple[np.ndarray | None, str | None]:
        """(w (2,), its source: "WIND" or "estimate"), or (None, None) with neither."""
        if self._msg is not None and 0.0 <= t_s - self._msg[0] <= FRESH_S:
            return self._msg[1].copy(), "WIND"
        if self.use_triangle and self._settled_s >= SETTLE_S:
            return self._w.copy(), "estimate"
        return None, None

    def estimate(self) -> np.ndarray | None:
        """The triangle's filtered wind once settled, whatever WIND says (for the record)."""
        return self._w.copy() if self._settled_s >= SETTLE_S else None
