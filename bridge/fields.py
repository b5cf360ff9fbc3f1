"""Field checks shared by the MAVLink codecs: wire ranges, ``FieldError``, angles, frames.

Pure Python (no dialect): the bounds that say "this field is broken", the checked conversions
every ``decode_*`` and ``encode_*`` of ``bridge.codec`` and ``bridge.detections`` use, the
quaternion <-> Euler conversions and the geodetic origin of the local NED frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

# ---- wire sentinels and ranges --------------------------------------------------------------
UINT16_MAX = 65535
INT16_MAX = 32767
UINT32_MAX = 2**32 - 1
INT32_MAX = 2**31 - 1
# time_boot_ms is a uint32: boot times past 2^32 ms (49.7 days) cannot be stamped. A time_usec
# beyond that is taken for UNIX time or garbage, neither of which is the boot clock we want.
MAX_BOOT_S = 2**32 / 1000.0
# Bounds that say "this field is broken", not "this flight is unusual".
MAX_LOCAL_M = 100_000.0          # the flat-earth local frame's reach (GeoOrigin)
MAX_SPEED_M_S = 150.0
MAX_RATE_RAD_S = 20.0
MIN_ALT_AMSL_M, MAX_ALT_AMSL_M = -1_000.0, 30_000.0
MAX_HEIGHT_M = 30_000.0
MAX_VARIANCE_M2 = 1e10
ANGLE_SLACK_RAD = 1e-3           # float32 pi is a little more than pi
QUAT_NORM_TOL = 1e-3
WH_PER_HJ = 1.0 / 36.0           # 1 Wh = 3600 J = 36 hJ

class FieldError(ValueError):
    """A message field that is NaN, infinite or out of range; the message should be dropped."""

    def __init__(self, msg_type: str, field: str, value, why: str):
        self.msg_type = msg_type
        self.field = field
        self.value = value
        self.why = why
        super().__init__(f"{msg_type}.{field} = {value!r}: {why}")


def finite(mt: str, field: str, x) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise FieldError(mt, field, x, "not finite")
    return x


def ranged(mt: str, field: str, x, lo: float, hi: float) -> float:
    x = finite(mt, field, x)
    if not lo <= x <= hi:
        raise FieldError(mt, field, x, f"outside [{lo:g}, {hi:g}]")
    return x


def int_ranged(mt: str, field: str, x: float, lo: int, hi: int) -> int:
    """Round a finite value to the wire integer, refusing what the field cannot hold."""
    v = round(finite(mt, field, x))
    if not lo <= v <= hi:
        raise FieldError(mt, field, x, f"does not fit the wire range [{lo}, {hi}]")
    return v


def boot_ms(mt: str, t_s: float) -> int:
    return int_ranged(mt, "time_boot_ms", ranged(mt, "time_boot_s", t_s, 0.0, MAX_BOOT_S) * 1e3,
                       0, UINT32_MAX)


def boot_us(mt: str, t_s: float) -> int:
    return round(ranged(mt, "time_boot_s", t_s, 0.0, MAX_BOOT_S) * 1e6)


def us_to_boot_s(mt: str, time_usec: int) -> float:
    t_s = time_usec * 1e-6
    if t_s > MAX_BOOT_S:
        raise FieldError(mt, "time_usec", time_usec, "not a time since boot (UNIX time?)")
    return t_s


def angle(mt: str, field: str, x, half_range: float) -> float:
    return ranged(mt, field, x, -half_range - ANGLE_SLACK_RAD, half_range + ANGLE_SLACK_RAD)


def wrap_pi(a_rad: float) -> float:
    """Angle wrapped to [-pi, pi]."""
    return math.remainder(a_rad, 2.0 * math.pi)


# ---- quaternions (w, x, y, z), aerospace Z-Y-X Euler angles ---------------------------------
def euler_to_quat(roll_rad: float, pitch_rad: float, yaw_rad: float) -> tuple[float, ...]:
    """q = qz(yaw) qy(pitch) qx(roll), as (w, x, y, z)."""
    cr, sr = math.cos(roll_rad / 2), math.sin(roll_rad / 2)
    cp, sp = math.cos(pitch_rad / 2), math.sin(pitch_rad / 2)
    cy, sy = math.cos(yaw_rad / 2), math.sin(yaw_rad / 2)
    return (cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy)


def quat_to_euler(q: Sequence[float]) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad of a unit quaternion (w, x, y, z)."""
    w, x, y, z = q
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


# ---- geodetic <-> local NED -----------------------------------------------------------------
# Metres per degree of latitude on ArduPilot's sphere (LOCATION_SCALING_FACTOR * 1e7), so the
# local frame agrees with the LOCAL_POSITION_NED of a real ArduPilot vehicle near its origin.
M_PER_DEG_LAT = 6378137.0 * math.pi / 180.0


@dataclass(frozen=True)
class GeoOrigin:
    """The geodetic origin of the local NED frame; flat-earth (equirectangular) conversion.

    ``north = (lat - lat0) * M_PER_DEG_LAT``, ``east = (lon - lon0) * M_PER_DEG_LAT * cos(lat0)``,
    ``down = alt0 - alt``. Against great-circle distance on the same sphere the error grows
    as distance^2 tan(lat0) / R: at lat 39 deg about 0.02 m at 1 km, 0.2 m at 3 km and 2 m at
    10 km from the origin (tests/test_bridge_codec.py), against a camera footprint of
    hundreds of metres; fine at the scales of one mission, not for long-range navigation.
    """

    lat_deg: float = 39.0
    lon_deg: float = -84.0
    alt_amsl_m: float = 300.0

    def __post_init__(self):
        ranged("GeoOrigin", "lat_deg", self.lat_deg, -85.0, 85.0)
        ranged("GeoOrigin", "lon_deg", self.lon_deg, -180.0, 180.0)
        ranged("GeoOrigin", "alt_amsl_m", self.alt_amsl_m, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)

    def to_ned(self, lat_deg: float, lon_deg: float, alt_amsl_m: float
               ) -> tuple[float, float, float]:
        """(north_m, east_m, down_m) of a geodetic point."""
        d_lon = wrap_pi(math.radians(lon_deg - self.lon_deg))  # across the antimeridian too
        north = (lat_deg - self.lat_deg) * M_PER_DEG_LAT
        east = math.degrees(d_lon) * M_PER_DEG_LAT * math.cos(math.radians(self.lat_deg))
        return north, east, self.alt_amsl_m - alt_amsl_m

    def to_geodetic(self, north_m: float, east_m: float, down_m: float
                    ) -> tuple[float, float, float]:
        """(lat_deg, lon_deg, alt_amsl_m) of a local NED point."""
        lat = self.lat_deg + north_m / M_PER_DEG_LAT
        lon = self.lon_deg + east_m / (M_PER_DEG_LAT * math.cos(math.radians(self.lat_deg)))
        lon = math.degrees(wrap_pi(math.radians(lon)))
        return lat, lon, self.alt_amsl_m - down_m
