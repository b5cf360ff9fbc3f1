"""The acceleration-to-throttle model: the daemon's forward acceleration as a thrust command.

SPEC ("Daemon to vehicle"): SET_ATTITUDE_TARGET carries ``thrust`` 0..1 from a documented
acceleration model that the sim vehicle inverts. One copy, shared by ``guidance.daemon`` (which
encodes) and ``sim_vehicle.server`` (which decodes).

The model is linear in both speed and acceleration::

    trim(V) = trim_lo + (trim_hi - trim_lo) (V - V_lo) / (V_hi - V_lo)   (V clamped to [V_lo, V_hi])
    thrust  = trim(V) + a / a_full                                       (clipped to [0, 1])
    a       = (thrust - trim(V)) a_full                                  (the inverse)

``trim(V)`` is the throttle that holds speed ``V`` in level flight (drag rises with speed: 35%
at the minimum speed, 65% at the maximum by default) and ``a_full`` the acceleration one unit
of throttle above trim gives. ``a_full`` is chosen so that the whole envelope fits the throttle
range exactly: ``a_full = a_max / min(trim_lo, 1 - trim_hi)``, so ``-a_max`` at ``V_lo`` is
throttle 0 and ``+a_max`` at ``V_hi`` is throttle 1 (5.71 m/s^2 per unit with the SPEC's
+-2 m/s^2). Inside the envelope the round trip ``accel(throttle(a, V), V) = a`` is exact.

On a real ArduPlane the thrust becomes a raw throttle percentage (thrust * 100) when
TRIM_THROTTLE > 1: set ``trim_lo``/``trim_hi`` from the aircraft's measured throttle at its
minimum and maximum cruise speeds (TRIM_THROTTLE is the value at TRIM_ARSPD_CM), or leave the
speed to the autopilot with MAV_CMD_GUIDED_CHANGE_SPEED (``guidance.daemon``'s ardupilot
profile sends both).
"""

from __future__ import annotations

from dataclasses import dataclass

from guidance.config import Config

TRIM_AT_MIN_SPEED = 0.35
TRIM_AT_MAX_SPEED = 0.65


@dataclass(frozen=True)
class ThrustModel:
    """``throttle(accel, speed)`` and its inverse ``accel(throttle, speed)``, see the module."""

    min_speed_m_s: float
    max_speed_m_s: float
    max_accel_m_s2: float
    trim_lo: float = TRIM_AT_MIN_SPEED
    trim_hi: float = TRIM_AT_MAX_SPEED

    def __post_init__(self):
        if not 0.0 < self.trim_lo <= self.trim_hi < 1.0:
            raise ValueError(f"trims must satisfy 0 < trim_lo <= trim_hi < 1, got "
                             f"{self.trim_lo}, {self.trim_hi}")
        if not self.max_speed_m_s >= self.min_speed_m_s > 0.0:
            raise ValueError(f"speeds must satisfy 0 < min <= max, got {self.min_speed_m_s}, "
                             f"{self.max_speed_m_s}")
        if not self.max_accel_m_s2 > 0.0:
            raise ValueError(f"max_accel_m_s2 must be > 0, got {self.max_accel_m_s2}")

    @classmethod
    def from_config(cls, cfg: Config) -> ThrustModel:
        u = cfg.uav
        return cls(u.min_speed_m_s, u.max_speed_m_s, u.max_accel_m_s2)

    @property
    def accel_per_throttle_m_s2(self) -> float:
        """a_full = a_max / min(trim_lo, 1 - trim_hi)."""
        return self.max_accel_m_s2 / min(self.trim_lo, 1.0 - self.trim_hi)

    def trim(self, speed_m_s: float) -> float:
        """Throttle 0..1 that holds ``speed_m_s`` (linear between the speed limits)."""
        span = self.max_speed_m_s - self.min_speed_m_s
        w = 0.0 if span <= 0.0 else (speed_m_s - self.min_speed_m_s) / span
        w = min(max(w, 0.0), 1.0)
        return self.trim_lo + w * (self.trim_hi - self.trim_lo)

    def throttle(self, accel_m_s2: float, speed_m_s: float) -> float:
        """thrust = clip(trim(V) + a / a_full, 0, 1)."""
        return min(max(self.trim(speed_m_s) + accel_m_s2 / self.accel_per_throttle_m_s2, 0.0),
                   1.0)

    def accel(self, throttle_norm: float, speed_m_s: float) -> float:
        """a = clip((thrust - trim(V)) a_full, -a_max, a_max): the sim's inverse."""
        a = (throttle_norm - self.trim(speed_m_s)) * self.accel_per_throttle_m_s2
        return min(max(a, -self.max_accel_m_s2), self.max_accel_m_s2)
