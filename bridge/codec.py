"""Pure conversions between pymavlink message objects and typed values with units in their names.

Wire units live here and nowhere else: degE7 (1e-7 deg), mm, cm/s, cdeg (0.01 deg), hJ
(hectojoule, 36 hJ = 1 Wh), cA (0.01 A), mAh, mV, % and time_boot_ms / time_usec. Every
``decode_*`` takes a message of the fovtrack dialect (``bridge.dialect.fovtrack``, a superset
of common.xml) and returns a frozen dataclass; a NaN, infinite or out-of-range field raises
``FieldError`` (a ``ValueError``) naming the message, the field and the value, so a caller can
count it and drop the message. MAVLink's "unknown" sentinels (-1, UINT16_MAX) become ``None``.
Every ``encode_*`` checks its inputs the same way and returns a message object ready for
``Link.send`` (which stamps sequence, ids and signature).

Times: ``time_boot_s`` is seconds since vehicle boot as the vehicle stamped it;
``bridge.clock.VehicleClock`` turns it into the daemon's monotonic vehicle time.
Frames: local NED in metres (north, east, down) about a geodetic origin; ``GeoOrigin`` converts,
flat-earth (see there).
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from bridge.dialect import fovtrack as mavlink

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

# ---- identifiers the rest of the project needs (no one else imports the dialect) ------------
MAV_COMP_ID_AUTOPILOT1 = mavlink.MAV_COMP_ID_AUTOPILOT1            # 1
MAV_COMP_ID_CAMERA = mavlink.MAV_COMP_ID_CAMERA                    # 100
MAV_COMP_ID_ONBOARD_COMPUTER = mavlink.MAV_COMP_ID_ONBOARD_COMPUTER  # 191
MAV_TYPE_FIXED_WING = mavlink.MAV_TYPE_FIXED_WING
MAV_TYPE_GCS = mavlink.MAV_TYPE_GCS
MAV_TYPE_ONBOARD_CONTROLLER = mavlink.MAV_TYPE_ONBOARD_CONTROLLER
MAV_TYPE_CAMERA = mavlink.MAV_TYPE_CAMERA
MAV_AUTOPILOT_ARDUPILOTMEGA = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
MAV_AUTOPILOT_PX4 = mavlink.MAV_AUTOPILOT_PX4
MAV_AUTOPILOT_INVALID = mavlink.MAV_AUTOPILOT_INVALID
MAV_MODE_FLAG_SAFETY_ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_GUIDED_ENABLED = mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
MAV_STATE_ACTIVE = mavlink.MAV_STATE_ACTIVE
MAV_RESULT_ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
MAV_RESULT_UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
MAV_RESULT_DENIED = mavlink.MAV_RESULT_DENIED
MAV_CMD_DO_SET_MODE = mavlink.MAV_CMD_DO_SET_MODE                  # 176
MAV_CMD_DO_CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED          # 178
MAV_CMD_GUIDED_CHANGE_SPEED = mavlink.MAV_CMD_GUIDED_CHANGE_SPEED  # 43000
MAV_CMD_SET_MESSAGE_INTERVAL = mavlink.MAV_CMD_SET_MESSAGE_INTERVAL  # 511
MAV_CMD_REQUEST_MESSAGE = mavlink.MAV_CMD_REQUEST_MESSAGE          # 512
MAV_PROTOCOL_CAPABILITY_MAVLINK2 = mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET = mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
MAV_MISSION_ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
MAV_MISSION_TYPE_MISSION = mavlink.MAV_MISSION_TYPE_MISSION
MSG_ID = {cls.msgname: cls.id for cls in mavlink.mavlink_map.values()}  # "HEARTBEAT" -> 0

# ArduPlane custom modes (heartbeat custom_mode; DO_SET_MODE param2).
ARDUPLANE_MODE_LOITER = 12
ARDUPLANE_MODE_GUIDED = 15
# PX4 custom_mode packs main_mode in bits 16..23; OFFBOARD is main mode 6.
PX4_MAIN_MODE_OFFBOARD = 6

# ---- SET_ATTITUDE_TARGET type_mask ----------------------------------------------------------
# Standard bits (common.xml ATTITUDE_TARGET_TYPEMASK): 1, 2, 4 ignore body roll/pitch/yaw rate,
# 64 ignore throttle, 128 ignore the attitude quaternion. There is no "ignore yaw angle" bit.
TYPEMASK_BODY_RATES_IGNORE = 1 | 2 | 4
TYPEMASK_THROTTLE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
TYPEMASK_ATTITUDE_IGNORE = mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
# ArduPlane (GUIDED) reads the mask its own way: it inverts it, and with bit 128 set treats the
# rate bits as "which Euler angle of the quaternion NOT to take" (its GCS_Mavlink.cpp,
# handle_set_attitude_target). 134 = 128|4|2: roll from the quaternion, pitch left to TECS,
# yaw off (the rudder would chase the yaw it is given), throttle = thrust * 100 (used when
# TRIM_THROTTLE > 1). 132 = roll and pitch; 198 = roll only, throttle off.
TYPE_MASK_ARDUPLANE = 134
# PX4 (OFFBOARD, fixed wing) reads the standard meaning: 7 = ignore the body rates, take the
# quaternion and the thrust. Its fixed-wing attitude controller takes roll and pitch and
# coordinates yaw itself, so yaw = 0 in the quaternion is not obeyed as a heading (check
# against the firmware a user names).
TYPE_MASK_PX4 = TYPEMASK_BODY_RATES_IGNORE


class FieldError(ValueError):
    """A message field that is NaN, infinite or out of range; the message should be dropped."""

    def __init__(self, msg_type: str, field: str, value, why: str):
        self.msg_type = msg_type
        self.field = field
        self.value = value
        self.why = why
        super().__init__(f"{msg_type}.{field} = {value!r}: {why}")


def _finite(mt: str, field: str, x) -> float:
    x = float(x)
    if not math.isfinite(x):
        raise FieldError(mt, field, x, "not finite")
    return x


def _ranged(mt: str, field: str, x, lo: float, hi: float) -> float:
    x = _finite(mt, field, x)
    if not lo <= x <= hi:
        raise FieldError(mt, field, x, f"outside [{lo:g}, {hi:g}]")
    return x


def _int_ranged(mt: str, field: str, x: float, lo: int, hi: int) -> int:
    """Round a finite value to the wire integer, refusing what the field cannot hold."""
    v = round(_finite(mt, field, x))
    if not lo <= v <= hi:
        raise FieldError(mt, field, x, f"does not fit the wire range [{lo}, {hi}]")
    return v


def _boot_ms(mt: str, t_s: float) -> int:
    return _int_ranged(mt, "time_boot_ms", _ranged(mt, "time_boot_s", t_s, 0.0, MAX_BOOT_S) * 1e3,
                       0, UINT32_MAX)


def _boot_us(mt: str, t_s: float) -> int:
    return round(_ranged(mt, "time_boot_s", t_s, 0.0, MAX_BOOT_S) * 1e6)


def _us_to_boot_s(mt: str, time_usec: int) -> float:
    t_s = time_usec * 1e-6
    if t_s > MAX_BOOT_S:
        raise FieldError(mt, "time_usec", time_usec, "not a time since boot (UNIX time?)")
    return t_s


def _angle(mt: str, field: str, x, half_range: float) -> float:
    return _ranged(mt, field, x, -half_range - ANGLE_SLACK_RAD, half_range + ANGLE_SLACK_RAD)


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
        _ranged("GeoOrigin", "lat_deg", self.lat_deg, -85.0, 85.0)
        _ranged("GeoOrigin", "lon_deg", self.lon_deg, -180.0, 180.0)
        _ranged("GeoOrigin", "alt_amsl_m", self.alt_amsl_m, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)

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


# ---- telemetry values -----------------------------------------------------------------------
@dataclass(frozen=True)
class Heartbeat:
    mav_type: int
    autopilot: int
    base_mode: int
    custom_mode: int
    system_status: int

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def is_vehicle(self) -> bool:
        """What QGroundControl and pymavlink call a vehicle: not a GCS, onboard controller,
        gimbal or ADS-B receiver, and a valid autopilot."""
        return (self.mav_type not in (MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER,
                                      mavlink.MAV_TYPE_GIMBAL, mavlink.MAV_TYPE_ADSB)
                and self.autopilot != MAV_AUTOPILOT_INVALID)


@dataclass(frozen=True)
class Attitude:
    time_boot_s: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    rollspeed_rad_s: float
    pitchspeed_rad_s: float
    yawspeed_rad_s: float


@dataclass(frozen=True)
class GlobalPosition:
    time_boot_s: float
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    relative_alt_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    heading_deg: float | None  # None: not sent


@dataclass(frozen=True)
class LocalPosition:
    time_boot_s: float
    north_m: float
    east_m: float
    down_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float


@dataclass(frozen=True)
class VfrHud:
    airspeed_m_s: float
    groundspeed_m_s: float
    heading_deg: float
    throttle_norm: float
    alt_amsl_m: float
    climb_m_s: float


@dataclass(frozen=True)
class SysStatus:
    voltage_v: float | None
    current_a: float | None
    remaining_pct: float | None


@dataclass(frozen=True)
class Battery:
    """BATTERY_STATUS in SI-ish units; None where the vehicle sent "unknown"."""

    energy_consumed_wh: float | None
    current_a: float | None
    consumed_mah: float | None
    voltage_v: float | None
    remaining_pct: float | None


@dataclass(frozen=True)
class SystemTime:
    time_unix_s: float | None  # None: the vehicle has no UNIX time
    time_boot_s: float


@dataclass(frozen=True)
class HomePosition:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    north_m: float
    east_m: float
    down_m: float


@dataclass(frozen=True)
class AttitudeTarget:
    """SET_ATTITUDE_TARGET: the Euler angles of its quaternion and the raw type_mask.

    Which of them the receiver obeys depends on the autopilot: see ``arduplane_axes`` and
    ``px4_axes``.
    """

    time_boot_s: float
    target_system: int
    target_component: int
    type_mask: int
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    body_roll_rate_rad_s: float
    body_pitch_rate_rad_s: float
    body_yaw_rate_rad_s: float
    thrust_norm: float


@dataclass(frozen=True)
class CommandLong:
    target_system: int
    target_component: int
    command: int
    confirmation: int
    params: tuple[float, float, float, float, float, float, float]  # NaN is legal here


@dataclass(frozen=True)
class CommandAck:
    command: int
    result: int
    progress: int
    result_param2: int
    target_system: int
    target_component: int


@dataclass(frozen=True)
class AxesUsed:
    """Which parts of a SET_ATTITUDE_TARGET a receiver takes."""

    roll: bool
    pitch: bool
    yaw: bool
    throttle: bool


def arduplane_axes(type_mask: int) -> AxesUsed:
    """ArduPlane's reading of type_mask (GUIDED): invert, then rate bits select Euler angles."""
    inv = (type_mask ^ 0xFF) & 0xFF
    att = inv & 0b10000111
    all_angles = att == 0b10000000
    return AxesUsed(roll=bool(att & 0b10000001) or all_angles,
                    pitch=bool(att & 0b10000010) or all_angles,
                    yaw=bool(att & 0b10000100) or all_angles,
                    throttle=bool(inv & 0b01000000))


def px4_axes(type_mask: int) -> AxesUsed:
    """PX4's (standard) reading: the whole quaternion unless bit 128, thrust unless bit 64."""
    att = not type_mask & TYPEMASK_ATTITUDE_IGNORE
    return AxesUsed(roll=att, pitch=att, yaw=att, throttle=not type_mask & TYPEMASK_THROTTLE_IGNORE)


# ---- telemetry decoders ---------------------------------------------------------------------
def decode_heartbeat(msg) -> Heartbeat:
    return Heartbeat(msg.type, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status)


def decode_attitude(msg) -> Attitude:
    mt = "ATTITUDE"
    return Attitude(
        time_boot_s=msg.time_boot_ms * 1e-3,                   # ms -> s
        roll_rad=_angle(mt, "roll", msg.roll, math.pi),
        pitch_rad=_angle(mt, "pitch", msg.pitch, math.pi / 2),
        yaw_rad=wrap_pi(_angle(mt, "yaw", msg.yaw, 2 * math.pi)),
        rollspeed_rad_s=_ranged(mt, "rollspeed", msg.rollspeed, -MAX_RATE_RAD_S, MAX_RATE_RAD_S),
        pitchspeed_rad_s=_ranged(mt, "pitchspeed", msg.pitchspeed, -MAX_RATE_RAD_S,
                                 MAX_RATE_RAD_S),
        yawspeed_rad_s=_ranged(mt, "yawspeed", msg.yawspeed, -MAX_RATE_RAD_S, MAX_RATE_RAD_S))


def decode_global_position_int(msg) -> GlobalPosition:
    mt = "GLOBAL_POSITION_INT"
    lat = msg.lat * 1e-7                                       # degE7 -> deg
    lon = msg.lon * 1e-7
    if not -90.0 <= lat <= 90.0:
        raise FieldError(mt, "lat", msg.lat, "latitude outside [-90, 90] deg")
    if not -180.0 <= lon <= 180.0:
        raise FieldError(mt, "lon", msg.lon, "longitude outside [-180, 180] deg")
    alt = _ranged(mt, "alt", msg.alt * 1e-3, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)  # mm -> m
    if msg.hdg == UINT16_MAX:
        heading = None
    elif msg.hdg <= 35999:
        heading = msg.hdg * 1e-2                               # cdeg -> deg
    else:
        raise FieldError(mt, "hdg", msg.hdg, "heading outside [0, 35999] cdeg")
    return GlobalPosition(
        time_boot_s=msg.time_boot_ms * 1e-3, lat_deg=lat, lon_deg=lon, alt_amsl_m=alt,
        relative_alt_m=msg.relative_alt * 1e-3,
        vn_m_s=msg.vx * 1e-2, ve_m_s=msg.vy * 1e-2, vd_m_s=msg.vz * 1e-2,  # cm/s -> m/s
        heading_deg=heading)


def decode_local_position_ned(msg) -> LocalPosition:
    mt = "LOCAL_POSITION_NED"
    m, v = MAX_LOCAL_M, MAX_SPEED_M_S
    return LocalPosition(
        time_boot_s=msg.time_boot_ms * 1e-3,
        north_m=_ranged(mt, "x", msg.x, -m, m), east_m=_ranged(mt, "y", msg.y, -m, m),
        down_m=_ranged(mt, "z", msg.z, -m, m),
        vn_m_s=_ranged(mt, "vx", msg.vx, -v, v), ve_m_s=_ranged(mt, "vy", msg.vy, -v, v),
        vd_m_s=_ranged(mt, "vz", msg.vz, -v, v))


def decode_vfr_hud(msg) -> VfrHud:
    mt = "VFR_HUD"
    if msg.throttle > 100:
        raise FieldError(mt, "throttle", msg.throttle, "outside [0, 100] %")
    return VfrHud(
        airspeed_m_s=_ranged(mt, "airspeed", msg.airspeed, -MAX_SPEED_M_S, MAX_SPEED_M_S),
        groundspeed_m_s=_ranged(mt, "groundspeed", msg.groundspeed, 0.0, MAX_SPEED_M_S),
        heading_deg=float(_int_ranged(mt, "heading", msg.heading, 0, 360)),
        throttle_norm=msg.throttle / 100.0,                    # % -> 0..1
        alt_amsl_m=_ranged(mt, "alt", msg.alt, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M),
        climb_m_s=_ranged(mt, "climb", msg.climb, -MAX_SPEED_M_S, MAX_SPEED_M_S))


def _remaining_pct(mt: str, raw: int) -> float | None:
    if raw == -1:
        return None
    if not 0 <= raw <= 100:
        raise FieldError(mt, "battery_remaining", raw, "outside [0, 100] % (or -1)")
    return float(raw)


def decode_sys_status(msg) -> SysStatus:
    mt = "SYS_STATUS"
    return SysStatus(
        voltage_v=None if msg.voltage_battery == UINT16_MAX else msg.voltage_battery * 1e-3,
        current_a=None if msg.current_battery == -1 else msg.current_battery * 1e-2,  # cA -> A
        remaining_pct=_remaining_pct(mt, msg.battery_remaining))


def decode_battery_status(msg) -> Battery:
    """Voltage is the sum of the cells sent (cell 0 alone when the pack voltage is sent)."""
    mt = "BATTERY_STATUS"
    if msg.energy_consumed < -1:
        raise FieldError(mt, "energy_consumed", msg.energy_consumed, "negative (and not -1)")
    if msg.current_consumed < -1:
        raise FieldError(mt, "current_consumed", msg.current_consumed, "negative (and not -1)")
    cells = [c for c in msg.voltages if c != UINT16_MAX]
    cells += [c for c in getattr(msg, "voltages_ext", ()) if c not in (0, UINT16_MAX)]
    return Battery(
        energy_consumed_wh=None if msg.energy_consumed == -1
        else msg.energy_consumed * WH_PER_HJ,                  # hJ -> Wh: 36 hJ = 1 Wh
        current_a=None if msg.current_battery == -1 else msg.current_battery * 1e-2,  # cA -> A
        consumed_mah=None if msg.current_consumed == -1 else float(msg.current_consumed),
        voltage_v=sum(cells) * 1e-3 if cells else None,        # mV -> V
        remaining_pct=_remaining_pct(mt, msg.battery_remaining))


def decode_system_time(msg) -> SystemTime:
    return SystemTime(time_unix_s=msg.time_unix_usec * 1e-6 if msg.time_unix_usec else None,
                      time_boot_s=msg.time_boot_ms * 1e-3)


def decode_home_position(msg) -> HomePosition:
    mt = "HOME_POSITION"
    lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FieldError(mt, "latitude/longitude", (msg.latitude, msg.longitude), "off the globe")
    m = MAX_LOCAL_M
    return HomePosition(
        lat_deg=lat, lon_deg=lon,
        alt_amsl_m=_ranged(mt, "altitude", msg.altitude * 1e-3, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M),
        north_m=_ranged(mt, "x", msg.x, -m, m), east_m=_ranged(mt, "y", msg.y, -m, m),
        down_m=_ranged(mt, "z", msg.z, -m, m))


def decode_set_attitude_target(msg) -> AttitudeTarget:
    mt = "SET_ATTITUDE_TARGET"
    q = [_finite(mt, f"q[{i}]", c) for i, c in enumerate(msg.q)]
    norm = math.sqrt(sum(c * c for c in q))
    if abs(norm - 1.0) > QUAT_NORM_TOL:
        # ArduPlane takes Euler angles from q even with bit 128 set: refuse a broken q always.
        raise FieldError(mt, "q", tuple(q), f"not a unit quaternion (norm {norm:.6g})")
    roll, pitch, yaw = quat_to_euler([c / norm for c in q])
    r = MAX_RATE_RAD_S
    return AttitudeTarget(
        time_boot_s=msg.time_boot_ms * 1e-3, target_system=msg.target_system,
        target_component=msg.target_component, type_mask=msg.type_mask,
        roll_rad=roll, pitch_rad=pitch, yaw_rad=yaw,
        body_roll_rate_rad_s=_ranged(mt, "body_roll_rate", msg.body_roll_rate, -r, r),
        body_pitch_rate_rad_s=_ranged(mt, "body_pitch_rate", msg.body_pitch_rate, -r, r),
        body_yaw_rate_rad_s=_ranged(mt, "body_yaw_rate", msg.body_yaw_rate, -r, r),
        thrust_norm=_ranged(mt, "thrust", msg.thrust, 0.0, 1.0))


def decode_command_long(msg) -> CommandLong:
    """No range checks on the params: their meaning depends on the command (NaN is legal)."""
    return CommandLong(msg.target_system, msg.target_component, msg.command, msg.confirmation,
                       (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                        msg.param6, msg.param7))


def decode_command_ack(msg) -> CommandAck:
    return CommandAck(msg.command, msg.result, msg.progress, msg.result_param2,
                      msg.target_system, msg.target_component)


# ---- telemetry and command encoders ---------------------------------------------------------
def encode_heartbeat(mav_type: int, autopilot: int, base_mode: int, custom_mode: int,
                     system_status: int = MAV_STATE_ACTIVE):
    return mavlink.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode,
                                             system_status, 3)


def encode_attitude(time_boot_s: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
                    rollspeed_rad_s: float = 0.0, pitchspeed_rad_s: float = 0.0,
                    yawspeed_rad_s: float = 0.0):
    mt = "ATTITUDE"
    return mavlink.MAVLink_attitude_message(
        _boot_ms(mt, time_boot_s), _angle(mt, "roll", roll_rad, math.pi),
        _angle(mt, "pitch", pitch_rad, math.pi / 2),
        wrap_pi(_finite(mt, "yaw", yaw_rad)),
        _finite(mt, "rollspeed", rollspeed_rad_s), _finite(mt, "pitchspeed", pitchspeed_rad_s),
        _finite(mt, "yawspeed", yawspeed_rad_s))


def encode_global_position_int(time_boot_s: float, lat_deg: float, lon_deg: float,
                               alt_amsl_m: float, relative_alt_m: float, vn_m_s: float,
                               ve_m_s: float, vd_m_s: float, heading_deg: float | None):
    mt = "GLOBAL_POSITION_INT"
    hdg = (UINT16_MAX if heading_deg is None
           else round(_finite(mt, "heading_deg", heading_deg) % 360.0 * 100.0) % 36000)
    return mavlink.MAVLink_global_position_int_message(
        _boot_ms(mt, time_boot_s),
        _int_ranged(mt, "lat", _ranged(mt, "lat_deg", lat_deg, -90, 90) * 1e7,
                    -INT32_MAX, INT32_MAX),                    # deg -> degE7
        _int_ranged(mt, "lon", _ranged(mt, "lon_deg", lon_deg, -180, 180) * 1e7,
                    -INT32_MAX, INT32_MAX),
        _int_ranged(mt, "alt", alt_amsl_m * 1e3, -INT32_MAX, INT32_MAX),     # m -> mm
        _int_ranged(mt, "relative_alt", relative_alt_m * 1e3, -INT32_MAX, INT32_MAX),
        _int_ranged(mt, "vx", vn_m_s * 1e2, -INT16_MAX, INT16_MAX),         # m/s -> cm/s
        _int_ranged(mt, "vy", ve_m_s * 1e2, -INT16_MAX, INT16_MAX),
        _int_ranged(mt, "vz", vd_m_s * 1e2, -INT16_MAX, INT16_MAX),
        hdg)                                                   # deg -> cdeg


def encode_local_position_ned(time_boot_s: float, north_m: float, east_m: float, down_m: float,
                              vn_m_s: float, ve_m_s: float, vd_m_s: float):
    mt = "LOCAL_POSITION_NED"
    return mavlink.MAVLink_local_position_ned_message(
        _boot_ms(mt, time_boot_s), _finite(mt, "north_m", north_m), _finite(mt, "east_m", east_m),
        _finite(mt, "down_m", down_m), _finite(mt, "vn_m_s", vn_m_s),
        _finite(mt, "ve_m_s", ve_m_s), _finite(mt, "vd_m_s", vd_m_s))


def encode_vfr_hud(airspeed_m_s: float, groundspeed_m_s: float, heading_deg: float,
                   throttle_norm: float, alt_amsl_m: float, climb_m_s: float):
    mt = "VFR_HUD"
    return mavlink.MAVLink_vfr_hud_message(
        _finite(mt, "airspeed_m_s", airspeed_m_s), _finite(mt, "groundspeed_m_s", groundspeed_m_s),
        round(_finite(mt, "heading_deg", heading_deg)) % 360,
        _int_ranged(mt, "throttle", _ranged(mt, "throttle_norm", throttle_norm, 0, 1) * 100,
                    0, 100),                                   # 0..1 -> %
        _finite(mt, "alt_amsl_m", alt_amsl_m), _finite(mt, "climb_m_s", climb_m_s))


def _remaining_wire(mt: str, remaining_pct: float | None) -> int:
    return -1 if remaining_pct is None else _int_ranged(mt, "battery_remaining", remaining_pct,
                                                        0, 100)


def encode_sys_status(voltage_v: float | None, current_a: float | None,
                      remaining_pct: float | None, sensors: int = 0):
    mt = "SYS_STATUS"
    return mavlink.MAVLink_sys_status_message(
        sensors, sensors, sensors, 0,
        UINT16_MAX if voltage_v is None
        else _int_ranged(mt, "voltage_battery", voltage_v * 1e3, 0, UINT16_MAX - 1),  # V -> mV
        -1 if current_a is None
        else _int_ranged(mt, "current_battery", current_a * 1e2, -INT16_MAX, INT16_MAX),
        _remaining_wire(mt, remaining_pct), 0, 0, 0, 0, 0, 0)


def encode_battery_status(energy_consumed_wh: float | None, current_a: float | None,
                          consumed_mah: float | None, voltage_v: float | None,
                          remaining_pct: float | None = None, battery_id: int = 0):
    """Pack voltage in cell 0, the other cells unused (common.xml's rule for unknown cells).

    Energy is sent in whole hJ: a resolution of 1/36 Wh, 0.03% of a 400 s run's 11 Wh.
    """
    mt = "BATTERY_STATUS"
    volts = [UINT16_MAX] * 10
    if voltage_v is not None:
        volts[0] = _int_ranged(mt, "voltages[0]", voltage_v * 1e3, 0, UINT16_MAX - 1)  # V -> mV
    return mavlink.MAVLink_battery_status_message(
        battery_id, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX,
        volts,
        -1 if current_a is None
        else _int_ranged(mt, "current_battery", current_a * 1e2, -INT16_MAX, INT16_MAX),  # cA
        -1 if consumed_mah is None
        else _int_ranged(mt, "current_consumed", consumed_mah, 0, INT32_MAX),           # mAh
        -1 if energy_consumed_wh is None
        else _int_ranged(mt, "energy_consumed", energy_consumed_wh * 36.0, 0, INT32_MAX),  # hJ
        _remaining_wire(mt, remaining_pct))


def encode_system_time(time_unix_s: float | None, time_boot_s: float):
    mt = "SYSTEM_TIME"
    unix_us = 0 if time_unix_s is None else round(_ranged(mt, "time_unix_s", time_unix_s, 0,
                                                          2**63 / 1e6) * 1e6)
    return mavlink.MAVLink_system_time_message(unix_us, _boot_ms(mt, time_boot_s))


def encode_home_position(lat_deg: float, lon_deg: float, alt_amsl_m: float,
                         north_m: float = 0.0, east_m: float = 0.0, down_m: float = 0.0,
                         time_boot_s: float = 0.0):
    mt = "HOME_POSITION"
    return mavlink.MAVLink_home_position_message(
        _int_ranged(mt, "latitude", _ranged(mt, "lat_deg", lat_deg, -90, 90) * 1e7,
                    -INT32_MAX, INT32_MAX),
        _int_ranged(mt, "longitude", _ranged(mt, "lon_deg", lon_deg, -180, 180) * 1e7,
                    -INT32_MAX, INT32_MAX),
        _int_ranged(mt, "altitude", alt_amsl_m * 1e3, -INT32_MAX, INT32_MAX),
        _finite(mt, "north_m", north_m), _finite(mt, "east_m", east_m),
        _finite(mt, "down_m", down_m), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        _boot_us(mt, time_boot_s))


def encode_attitude_target(time_boot_s: float, bank_rad: float, thrust_norm: float, *,
                           target_system: int, target_component: int, type_mask: int):
    """SET_ATTITUDE_TARGET for a bank and a thrust: q from (roll = bank, pitch = 0, yaw = 0).

    ``type_mask``: ``TYPE_MASK_ARDUPLANE`` (134) or ``TYPE_MASK_PX4`` (7); see their notes.
    Yaw is 0 in the quaternion, never the heading: ArduPlane would drive the rudder with it.
    """
    mt = "SET_ATTITUDE_TARGET"
    bank = _ranged(mt, "bank_rad", bank_rad, -math.pi / 2, math.pi / 2)
    q = euler_to_quat(bank, 0.0, 0.0)                          # = (cos(bank/2), sin(bank/2), 0, 0)
    return mavlink.MAVLink_set_attitude_target_message(
        _boot_ms(mt, time_boot_s), target_system, target_component, type_mask, list(q),
        0.0, 0.0, 0.0, _ranged(mt, "thrust_norm", thrust_norm, 0.0, 1.0))


def encode_command_long(target_system: int, target_component: int, command: int,
                        params: Sequence[float] = (), confirmation: int = 0):
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    if len(p) != 7:
        raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
    return mavlink.MAVLink_command_long_message(target_system, target_component, command,
                                                confirmation, *p)


def encode_command_ack(command: int, result: int, *, target_system: int, target_component: int,
                       progress: int = 0, result_param2: int = 0):
    return mavlink.MAVLink_command_ack_message(command, result, progress, result_param2,
                                               target_system, target_component)


def encode_set_message_interval(target_system: int, target_component: int, msg_id: int,
                                rate_hz: float | None):
    """MAV_CMD_SET_MESSAGE_INTERVAL: param2 in us; ``rate_hz`` None stops it (-1), 0 = default."""
    if rate_hz is None:
        interval_us = -1.0
    elif rate_hz == 0:
        interval_us = 0.0
    else:
        interval_us = 1e6 / _ranged("COMMAND_LONG", "rate_hz", rate_hz, 1e-6, 1e6)
    return encode_command_long(target_system, target_component, MAV_CMD_SET_MESSAGE_INTERVAL,
                               (msg_id, interval_us))


def encode_request_message(target_system: int, target_component: int, msg_id: int):
    return encode_command_long(target_system, target_component, MAV_CMD_REQUEST_MESSAGE,
                               (msg_id,))


def encode_autopilot_version(capabilities: int, flight_sw_version: int = 0, vendor_id: int = 0,
                             product_id: int = 0, uid: int = 0):
    z8 = [0] * 8
    return mavlink.MAVLink_autopilot_version_message(capabilities, flight_sw_version, 0, 0, 0,
                                                     z8, z8, z8, vendor_id, product_id, uid)


def encode_param_value(name: str, value: float, index: int, count: int):
    if len(name.encode()) > 16:
        raise ValueError(f"parameter names have at most 16 bytes, got {name!r}")
    return mavlink.MAVLink_param_value_message(name.encode(), float(value),
                                               mavlink.MAV_PARAM_TYPE_REAL32, count, index)


def encode_mission_count(target_system: int, target_component: int, count: int = 0,
                         mission_type: int = MAV_MISSION_TYPE_MISSION):
    return mavlink.MAVLink_mission_count_message(target_system, target_component, count,
                                                 mission_type)


def encode_mission_ack(target_system: int, target_component: int,
                       result: int = MAV_MISSION_ACCEPTED,
                       mission_type: int = MAV_MISSION_TYPE_MISSION):
    return mavlink.MAVLink_mission_ack_message(target_system, target_component, result,
                                               mission_type)


# ---- autopilot profiles ---------------------------------------------------------------------
@dataclass(frozen=True)
class AutopilotProfile:
    """What the daemon says to one autopilot family (values from AUTOPILOTS.md; check them
    against the firmware a user names).

    ``mode_base``/``mode_custom``: MAV_CMD_DO_SET_MODE param1/param2 for the mode that obeys
    SET_ATTITUDE_TARGET; ``heartbeat_custom_mode``: the heartbeat's custom_mode in that mode.
    """

    name: str
    autopilot: int
    type_mask: int
    mode_base: int
    mode_custom: int
    heartbeat_custom_mode: int
    speed_command: int

    def in_control_mode(self, hb: Heartbeat) -> bool:
        return hb.autopilot == self.autopilot and hb.custom_mode == self.heartbeat_custom_mode

    def set_mode(self, target_system: int, target_component: int):
        return encode_command_long(target_system, target_component, MAV_CMD_DO_SET_MODE,
                                   (self.mode_base, self.mode_custom))

    def change_speed(self, target_system: int, target_component: int, airspeed_m_s: float,
                     slew_m_s2: float = 0.0):
        """ArduPlane: MAV_CMD_GUIDED_CHANGE_SPEED (0 = airspeed, m/s, slew m/s^2; repeating
        the same value does nothing). PX4: MAV_CMD_DO_CHANGE_SPEED (0 = airspeed, m/s,
        throttle -1 = no change)."""
        v = _ranged("COMMAND_LONG", "airspeed_m_s", airspeed_m_s, 0.0, MAX_SPEED_M_S)
        third = slew_m_s2 if self.speed_command == MAV_CMD_GUIDED_CHANGE_SPEED else -1.0
        return encode_command_long(target_system, target_component, self.speed_command,
                                   (0.0, v, third))


ARDUPILOT = AutopilotProfile("ardupilot", MAV_AUTOPILOT_ARDUPILOTMEGA, TYPE_MASK_ARDUPLANE,
                             MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, ARDUPLANE_MODE_GUIDED,
                             ARDUPLANE_MODE_GUIDED, MAV_CMD_GUIDED_CHANGE_SPEED)
PX4 = AutopilotProfile("px4", MAV_AUTOPILOT_PX4, TYPE_MASK_PX4,
                       MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_MAIN_MODE_OFFBOARD,
                       PX4_MAIN_MODE_OFFBOARD << 16, MAV_CMD_DO_CHANGE_SPEED)
PROFILES = {p.name: p for p in (ARDUPILOT, PX4)}


# ---- detections (fovtrack dialect) ----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class DetectionFrameHeader:
    """DETECTION_FRAME: the footprint looked at, (4, 2) north/east corners, and the camera pose.

    With the pose a receiver can rerun the projective test (``guidance.models.camera.in_fov``)
    instead of trusting the corners; on flat ground both agree.
    """

    time_boot_s: float
    frame_seq: int
    det_count: int
    footprint_ne_m: np.ndarray  # (4, 2), read-only
    camera_north_m: float
    camera_east_m: float
    camera_height_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True)
class DetectionReport:
    """DETECTION: one unlabeled ground detection with its 2x2 covariance."""

    time_boot_s: float
    frame_seq: int
    index: int
    north_m: float
    east_m: float
    cov_nn_m2: float
    cov_ne_m2: float
    cov_ee_m2: float
    score: float

    @property
    def pos_ne_m(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m])

    @property
    def cov_ne_m2_matrix(self) -> np.ndarray:
        return np.array([[self.cov_nn_m2, self.cov_ne_m2], [self.cov_ne_m2, self.cov_ee_m2]])


def _check_quad(mt: str, corners: np.ndarray) -> None:
    """A convex, non-degenerate quadrilateral (either winding), as points_in_quad needs."""
    cross = []
    for i in range(4):
        a, b, c = corners[i], corners[(i + 1) % 4], corners[(i + 2) % 4]
        cross.append((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]))
    if not (all(x > 0 for x in cross) or all(x < 0 for x in cross)):
        raise FieldError(mt, "fp_north/fp_east", corners.tolist(),
                         "footprint is not a convex quadrilateral")


def decode_detection_frame(msg) -> DetectionFrameHeader:
    mt = "DETECTION_FRAME"
    m = MAX_LOCAL_M
    fp = np.array([[_ranged(mt, f"fp_north[{i}]", n, -m, m), _ranged(mt, f"fp_east[{i}]", e, -m, m)]
                   for i, (n, e) in enumerate(zip(msg.fp_north, msg.fp_east, strict=True))])
    _check_quad(mt, fp)
    fp.setflags(write=False)
    return DetectionFrameHeader(
        time_boot_s=_us_to_boot_s(mt, msg.time_usec), frame_seq=msg.frame_seq,
        det_count=msg.det_count, footprint_ne_m=fp,
        camera_north_m=_ranged(mt, "cam_north", msg.cam_north, -m, m),
        camera_east_m=_ranged(mt, "cam_east", msg.cam_east, -m, m),
        camera_height_m=_ranged(mt, "cam_height", msg.cam_height, 0.0, MAX_HEIGHT_M),
        roll_rad=_angle(mt, "roll", msg.roll, math.pi),
        pitch_rad=_angle(mt, "pitch", msg.pitch, math.pi / 2),
        yaw_rad=wrap_pi(_angle(mt, "yaw", msg.yaw, 2 * math.pi)))


def decode_detection(msg) -> DetectionReport:
    mt = "DETECTION"
    m, v = MAX_LOCAL_M, MAX_VARIANCE_M2
    nn = _ranged(mt, "cov_nn", msg.cov_nn, 0.0, v)
    ee = _ranged(mt, "cov_ee", msg.cov_ee, 0.0, v)
    ne = _ranged(mt, "cov_ne", msg.cov_ne, -v, v)
    if nn <= 0.0 or ee <= 0.0 or nn * ee - ne * ne <= 0.0:     # SPD: det = nn ee - ne^2 > 0
        raise FieldError(mt, "cov", (nn, ne, ee), "covariance is not positive definite")
    return DetectionReport(
        time_boot_s=_us_to_boot_s(mt, msg.time_usec), frame_seq=msg.frame_seq, index=msg.index,
        north_m=_ranged(mt, "x", msg.x, -m, m), east_m=_ranged(mt, "y", msg.y, -m, m),
        cov_nn_m2=nn, cov_ne_m2=ne, cov_ee_m2=ee, score=_ranged(mt, "score", msg.score, 0.0, 1.0))


def encode_detection_frame(time_boot_s: float, frame_seq: int, det_count: int,
                           footprint_ne_m: np.ndarray, camera_north_m: float,
                           camera_east_m: float, camera_height_m: float, roll_rad: float,
                           pitch_rad: float, yaw_rad: float):
    mt = "DETECTION_FRAME"
    fp = np.asarray(footprint_ne_m, dtype=float)
    if fp.shape != (4, 2):
        raise FieldError(mt, "footprint_ne_m", fp.shape, "must be (4, 2)")
    for i in range(4):
        _finite(mt, f"fp_north[{i}]", fp[i, 0])
        _finite(mt, f"fp_east[{i}]", fp[i, 1])
    if not 0 <= det_count <= 255:
        raise FieldError(mt, "det_count", det_count, "outside [0, 255]")
    return mavlink.MAVLink_detection_frame_message(
        _boot_us(mt, time_boot_s), frame_seq % 2**32, det_count,
        fp[:, 0].tolist(), fp[:, 1].tolist(), _finite(mt, "camera_north_m", camera_north_m),
        _finite(mt, "camera_east_m", camera_east_m),
        _ranged(mt, "camera_height_m", camera_height_m, 0.0, MAX_HEIGHT_M),
        _angle(mt, "roll_rad", roll_rad, math.pi), _angle(mt, "pitch_rad", pitch_rad, math.pi / 2),
        wrap_pi(_finite(mt, "yaw_rad", yaw_rad)))


def encode_detection(time_boot_s: float, frame_seq: int, index: int, pos_ne_m: Sequence[float],
                     cov_ne_m2: np.ndarray, score: float = 1.0):
    mt = "DETECTION"
    c = np.asarray(cov_ne_m2, dtype=float)
    if c.shape != (2, 2):
        raise FieldError(mt, "cov_ne_m2", c.shape, "must be (2, 2)")
    if not 0 <= index <= 255:
        raise FieldError(mt, "index", index, "outside [0, 255]")
    return mavlink.MAVLink_detection_message(
        _boot_us(mt, time_boot_s), frame_seq % 2**32, index,
        _finite(mt, "north_m", pos_ne_m[0]), _finite(mt, "east_m", pos_ne_m[1]),
        _finite(mt, "cov_nn", c[0, 0]), _finite(mt, "cov_ne", 0.5 * (c[0, 1] + c[1, 0])),
        _finite(mt, "cov_ee", c[1, 1]), _ranged(mt, "score", score, 0.0, 1.0))


def encode_frame(frame, frame_seq: int, camera_north_m: float, camera_east_m: float,
                 camera_height_m: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
                 scores: Sequence[float] | None = None) -> list:
    """A ``guidance.tracker.Frame`` as its DETECTION_FRAME followed by its DETECTIONs.

    ``frame.t_s`` is taken as seconds since vehicle boot. At most 255 detections per frame.
    """
    pos = np.asarray(frame.positions_ne_m, dtype=float)
    covs = np.asarray(frame.covs_ne_m2, dtype=float)
    n = pos.shape[0]
    if pos.shape != (n, 2) or covs.shape != (n, 2, 2):
        raise ValueError(f"detections must be (n, 2) with covariances (n, 2, 2), got "
                         f"{pos.shape}, {covs.shape}")
    out = [encode_detection_frame(frame.t_s, frame_seq, n, frame.footprint_ne_m, camera_north_m,
                                  camera_east_m, camera_height_m, roll_rad, pitch_rad, yaw_rad)]
    for i in range(n):
        out.append(encode_detection(frame.t_s, frame_seq, i, pos[i], covs[i],
                                    1.0 if scores is None else scores[i]))
    return out


@dataclass(frozen=True, eq=False)
class AssembledFrame:
    """A DETECTION_FRAME with all of its DETECTIONs, ordered by index."""

    header: DetectionFrameHeader
    detections: tuple[DetectionReport, ...]

    def to_tracker_frame(self, t_s: float | None = None):
        """The ``guidance.tracker.Frame`` (t_s, positions (n, 2), covs (n, 2, 2), footprint (4, 2)).

        ``t_s``: the frame's time on the caller's clock (``VehicleClock``); default its boot
        time.
        """
        from guidance.tracker import Frame

        n = len(self.detections)
        pos = np.array([d.pos_ne_m for d in self.detections]).reshape(n, 2)
        covs = np.array([d.cov_ne_m2_matrix for d in self.detections]).reshape(n, 2, 2)
        return Frame(t_s=self.header.time_boot_s if t_s is None else t_s, positions_ne_m=pos,
                     covs_ne_m2=covs, footprint_ne_m=np.array(self.header.footprint_ne_m))


class FrameAssembler:
    """Joins a DETECTION_FRAME and its ``det_count`` DETECTIONs (arriving in any order).

    ``add`` returns an ``AssembledFrame`` when the last piece arrives, else None. At most
    ``max_pending`` frames wait; the oldest incomplete one is dropped and counted (a lost
    DETECTION must not become "looked and saw nothing"). Duplicates of a finished frame and
    detections with an index past det_count are counted and ignored.
    """

    def __init__(self, max_pending: int = 4, remember: int = 32):
        self.max_pending = max_pending
        self._pending: OrderedDict[int, list] = OrderedDict()  # seq -> [header, {index: det}]
        self._done: OrderedDict[int, None] = OrderedDict()
        self._remember = remember
        self.completed = 0
        self.dropped_incomplete = 0
        self.duplicates = 0
        self.inconsistent = 0

    def add(self, item: DetectionFrameHeader | DetectionReport) -> AssembledFrame | None:
        seq = item.frame_seq
        if seq in self._done:
            self.duplicates += 1
            return None
        slot = self._pending.get(seq)
        if slot is None:
            slot = self._pending[seq] = [None, {}]
            while len(self._pending) > self.max_pending:
                self._pending.popitem(last=False)
                self.dropped_incomplete += 1
        if isinstance(item, DetectionFrameHeader):
            if slot[0] is not None:
                self.duplicates += 1
                return None
            slot[0] = item
        else:
            if item.index in slot[1]:
                self.duplicates += 1
                return None
            slot[1][item.index] = item
        header, dets = slot
        if header is None:
            return None
        for k in [k for k in dets if k >= header.det_count]:
            del dets[k]
            self.inconsistent += 1
        if len(dets) < header.det_count:
            return None
        del self._pending[seq]
        self._done[seq] = None
        while len(self._done) > self._remember:
            self._done.popitem(last=False)
        self.completed += 1
        return AssembledFrame(header, tuple(dets[i] for i in range(header.det_count)))


# ---- dispatch -------------------------------------------------------------------------------
DECODERS: dict[str, Callable] = {
    "HEARTBEAT": decode_heartbeat,
    "ATTITUDE": decode_attitude,
    "GLOBAL_POSITION_INT": decode_global_position_int,
    "LOCAL_POSITION_NED": decode_local_position_ned,
    "VFR_HUD": decode_vfr_hud,
    "SYS_STATUS": decode_sys_status,
    "BATTERY_STATUS": decode_battery_status,
    "SYSTEM_TIME": decode_system_time,
    "HOME_POSITION": decode_home_position,
    "SET_ATTITUDE_TARGET": decode_set_attitude_target,
    "COMMAND_LONG": decode_command_long,
    "COMMAND_ACK": decode_command_ack,
    "DETECTION_FRAME": decode_detection_frame,
    "DETECTION": decode_detection,
}


def decode(msg):
    """The typed value of a message this codec knows, None for other types; FieldError if bad."""
    fn = DECODERS.get(msg.get_type())
    return None if fn is None else fn(msg)
