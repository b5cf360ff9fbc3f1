"""Pure conversions between pymavlink message objects and typed values with units in their names.

Telemetry and commands of common.xml here; the camera's messages in ``bridge.detections``, the
shared field checks, quaternions and ``GeoOrigin`` in ``bridge.fields``, the autopilot
profiles in ``bridge.profiles``. Wire units live in these modules and nowhere else: degE7
(1e-7 deg), mm, cm/s, cdeg (0.01 deg), hJ (hectojoule, 36 hJ = 1 Wh), cA (0.01 A), mAh, mV, %
and time_boot_ms / time_usec. Every
``decode_*`` takes a message of the fovtrack dialect (``bridge.dialect.fovtrack``, a superset
of common.xml) and returns a frozen dataclass; a NaN, infinite or out-of-range field raises
``FieldError`` (a ``ValueError``) naming the message, the field and the value, so a caller can
count it and drop the message. MAVLink's "unknown" sentinels (-1, UINT16_MAX) become ``None``.
Every ``encode_*`` checks its inputs the same way and returns a message object ready for
``Link.send`` (which stamps sequence, ids and signature).

Times: ``time_boot_s`` is seconds since vehicle boot as the vehicle stamped it;
``bridge.clock.VehicleClock`` turns it into the daemon's monotonic vehicle time.
Frames: local NED in metres (north, east, down) about a geodetic origin;
``bridge.fields.GeoOrigin`` converts, flat-earth (see there).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from bridge.detections import decode_detection, decode_detection_frame
from bridge.dialect import fovtrack as mavlink
from bridge.fields import (
    INT16_MAX,
    INT32_MAX,
    MAX_ALT_AMSL_M,
    MAX_LOCAL_M,
    MAX_RATE_RAD_S,
    MAX_SPEED_M_S,
    MIN_ALT_AMSL_M,
    QUAT_NORM_TOL,
    UINT16_MAX,
    WH_PER_HJ,
    FieldError,
    angle,
    boot_ms,
    boot_us,
    euler_to_quat,
    finite,
    int_ranged,
    quat_to_euler,
    ranged,
    wrap_pi,
)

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
MAV_CMD_GUIDED_CHANGE_ALTITUDE = mavlink.MAV_CMD_GUIDED_CHANGE_ALTITUDE  # 43001
MAV_FRAME_GLOBAL_RELATIVE_ALT = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT  # 3: metres above home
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
# handle_set_attitude_target). 198 = 128|64|4|2: roll from the quaternion and nothing else:
# pitch and throttle are TECS's, which holds the airspeed and height it is given with
# MAV_CMD_GUIDED_CHANGE_SPEED / _ALTITUDE; yaw off (the rudder would chase the yaw it is
# given). 134 would also take thrust * 100 as an open-loop throttle (when TRIM_THROTTLE > 1):
# never sent, a low one stalls the plane.
TYPE_MASK_ARDUPLANE = 198
# PX4 (OFFBOARD, fixed wing) reads the standard meaning: 7 = ignore the body rates, take the
# quaternion and the thrust. Its fixed-wing attitude controller takes roll and pitch and
# coordinates yaw itself, so yaw = 0 in the quaternion is not obeyed as a heading (check
# against the firmware a user names).
TYPE_MASK_PX4 = TYPEMASK_BODY_RATES_IGNORE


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
class CommandInt:
    target_system: int
    target_component: int
    command: int
    frame: int
    params: tuple[float, float, float, float]   # NaN is legal here
    x: int
    y: int
    z: float


@dataclass(frozen=True)
class GpsOrigin:
    """GPS_GLOBAL_ORIGIN: the geodetic point of the vehicle's local NED origin (EKF origin)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


@dataclass(frozen=True)
class CommandAck:
    command: int
    result: int
    progress: int
    result_param2: int
    target_system: int
    target_component: int


# ---- telemetry decoders ---------------------------------------------------------------------
def decode_heartbeat(msg) -> Heartbeat:
    return Heartbeat(msg.type, msg.autopilot, msg.base_mode, msg.custom_mode, msg.system_status)


def decode_attitude(msg) -> Attitude:
    mt = "ATTITUDE"
    return Attitude(
        time_boot_s=msg.time_boot_ms * 1e-3,                   # ms -> s
        roll_rad=angle(mt, "roll", msg.roll, math.pi),
        pitch_rad=angle(mt, "pitch", msg.pitch, math.pi / 2),
        yaw_rad=wrap_pi(angle(mt, "yaw", msg.yaw, 2 * math.pi)),
        rollspeed_rad_s=ranged(mt, "rollspeed", msg.rollspeed, -MAX_RATE_RAD_S, MAX_RATE_RAD_S),
        pitchspeed_rad_s=ranged(mt, "pitchspeed", msg.pitchspeed, -MAX_RATE_RAD_S,
                                 MAX_RATE_RAD_S),
        yawspeed_rad_s=ranged(mt, "yawspeed", msg.yawspeed, -MAX_RATE_RAD_S, MAX_RATE_RAD_S))


def decode_global_position_int(msg) -> GlobalPosition:
    mt = "GLOBAL_POSITION_INT"
    lat = msg.lat * 1e-7                                       # degE7 -> deg
    lon = msg.lon * 1e-7
    if not -90.0 <= lat <= 90.0:
        raise FieldError(mt, "lat", msg.lat, "latitude outside [-90, 90] deg")
    if not -180.0 <= lon <= 180.0:
        raise FieldError(mt, "lon", msg.lon, "longitude outside [-180, 180] deg")
    alt = ranged(mt, "alt", msg.alt * 1e-3, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)  # mm -> m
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
        north_m=ranged(mt, "x", msg.x, -m, m), east_m=ranged(mt, "y", msg.y, -m, m),
        down_m=ranged(mt, "z", msg.z, -m, m),
        vn_m_s=ranged(mt, "vx", msg.vx, -v, v), ve_m_s=ranged(mt, "vy", msg.vy, -v, v),
        vd_m_s=ranged(mt, "vz", msg.vz, -v, v))


def decode_vfr_hud(msg) -> VfrHud:
    mt = "VFR_HUD"
    if msg.throttle > 100:
        raise FieldError(mt, "throttle", msg.throttle, "outside [0, 100] %")
    return VfrHud(
        airspeed_m_s=ranged(mt, "airspeed", msg.airspeed, -MAX_SPEED_M_S, MAX_SPEED_M_S),
        groundspeed_m_s=ranged(mt, "groundspeed", msg.groundspeed, 0.0, MAX_SPEED_M_S),
        heading_deg=float(int_ranged(mt, "heading", msg.heading, 0, 360)),
        throttle_norm=msg.throttle / 100.0,                    # % -> 0..1
        alt_amsl_m=ranged(mt, "alt", msg.alt, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M),
        climb_m_s=ranged(mt, "climb", msg.climb, -MAX_SPEED_M_S, MAX_SPEED_M_S))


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
        alt_amsl_m=ranged(mt, "altitude", msg.altitude * 1e-3, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M),
        north_m=ranged(mt, "x", msg.x, -m, m), east_m=ranged(mt, "y", msg.y, -m, m),
        down_m=ranged(mt, "z", msg.z, -m, m))


def decode_set_attitude_target(msg) -> AttitudeTarget:
    mt = "SET_ATTITUDE_TARGET"
    q = [finite(mt, f"q[{i}]", c) for i, c in enumerate(msg.q)]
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
        body_roll_rate_rad_s=ranged(mt, "body_roll_rate", msg.body_roll_rate, -r, r),
        body_pitch_rate_rad_s=ranged(mt, "body_pitch_rate", msg.body_pitch_rate, -r, r),
        body_yaw_rate_rad_s=ranged(mt, "body_yaw_rate", msg.body_yaw_rate, -r, r),
        thrust_norm=ranged(mt, "thrust", msg.thrust, 0.0, 1.0))


def decode_command_long(msg) -> CommandLong:
    """No range checks on the params: their meaning depends on the command (NaN is legal)."""
    return CommandLong(msg.target_system, msg.target_component, msg.command, msg.confirmation,
                       (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5,
                        msg.param6, msg.param7))


def decode_command_int(msg) -> CommandInt:
    """Like COMMAND_LONG, no range checks on the params; z must be finite."""
    return CommandInt(msg.target_system, msg.target_component, msg.command, msg.frame,
                      (msg.param1, msg.param2, msg.param3, msg.param4), msg.x, msg.y,
                      finite("COMMAND_INT", "z", msg.z))


def decode_gps_global_origin(msg) -> GpsOrigin:
    mt = "GPS_GLOBAL_ORIGIN"
    lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7          # degE7 -> deg
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FieldError(mt, "latitude/longitude", (msg.latitude, msg.longitude), "off the globe")
    return GpsOrigin(lat, lon, ranged(mt, "altitude", msg.altitude * 1e-3, MIN_ALT_AMSL_M,
                                      MAX_ALT_AMSL_M))                     # mm -> m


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
        boot_ms(mt, time_boot_s), angle(mt, "roll", roll_rad, math.pi),
        angle(mt, "pitch", pitch_rad, math.pi / 2),
        wrap_pi(finite(mt, "yaw", yaw_rad)),
        finite(mt, "rollspeed", rollspeed_rad_s), finite(mt, "pitchspeed", pitchspeed_rad_s),
        finite(mt, "yawspeed", yawspeed_rad_s))


def encode_global_position_int(time_boot_s: float, lat_deg: float, lon_deg: float,
                               alt_amsl_m: float, relative_alt_m: float, vn_m_s: float,
                               ve_m_s: float, vd_m_s: float, heading_deg: float | None):
    mt = "GLOBAL_POSITION_INT"
    hdg = (UINT16_MAX if heading_deg is None
           else round(finite(mt, "heading_deg", heading_deg) % 360.0 * 100.0) % 36000)
    return mavlink.MAVLink_global_position_int_message(
        boot_ms(mt, time_boot_s),
        int_ranged(mt, "lat", ranged(mt, "lat_deg", lat_deg, -90, 90) * 1e7,
                    -INT32_MAX, INT32_MAX),                    # deg -> degE7
        int_ranged(mt, "lon", ranged(mt, "lon_deg", lon_deg, -180, 180) * 1e7,
                    -INT32_MAX, INT32_MAX),
        int_ranged(mt, "alt", alt_amsl_m * 1e3, -INT32_MAX, INT32_MAX),     # m -> mm
        int_ranged(mt, "relative_alt", relative_alt_m * 1e3, -INT32_MAX, INT32_MAX),
        int_ranged(mt, "vx", vn_m_s * 1e2, -INT16_MAX, INT16_MAX),         # m/s -> cm/s
        int_ranged(mt, "vy", ve_m_s * 1e2, -INT16_MAX, INT16_MAX),
        int_ranged(mt, "vz", vd_m_s * 1e2, -INT16_MAX, INT16_MAX),
        hdg)                                                   # deg -> cdeg


def encode_local_position_ned(time_boot_s: float, north_m: float, east_m: float, down_m: float,
                              vn_m_s: float, ve_m_s: float, vd_m_s: float):
    mt = "LOCAL_POSITION_NED"
    return mavlink.MAVLink_local_position_ned_message(
        boot_ms(mt, time_boot_s), finite(mt, "north_m", north_m), finite(mt, "east_m", east_m),
        finite(mt, "down_m", down_m), finite(mt, "vn_m_s", vn_m_s),
        finite(mt, "ve_m_s", ve_m_s), finite(mt, "vd_m_s", vd_m_s))


def encode_vfr_hud(airspeed_m_s: float, groundspeed_m_s: float, heading_deg: float,
                   throttle_norm: float, alt_amsl_m: float, climb_m_s: float):
    mt = "VFR_HUD"
    return mavlink.MAVLink_vfr_hud_message(
        finite(mt, "airspeed_m_s", airspeed_m_s), finite(mt, "groundspeed_m_s", groundspeed_m_s),
        round(finite(mt, "heading_deg", heading_deg)) % 360,
        int_ranged(mt, "throttle", ranged(mt, "throttle_norm", throttle_norm, 0, 1) * 100,
                    0, 100),                                   # 0..1 -> %
        finite(mt, "alt_amsl_m", alt_amsl_m), finite(mt, "climb_m_s", climb_m_s))


def _remaining_wire(mt: str, remaining_pct: float | None) -> int:
    return -1 if remaining_pct is None else int_ranged(mt, "battery_remaining", remaining_pct,
                                                        0, 100)


def encode_sys_status(voltage_v: float | None, current_a: float | None,
                      remaining_pct: float | None, sensors: int = 0):
    mt = "SYS_STATUS"
    return mavlink.MAVLink_sys_status_message(
        sensors, sensors, sensors, 0,
        UINT16_MAX if voltage_v is None
        else int_ranged(mt, "voltage_battery", voltage_v * 1e3, 0, UINT16_MAX - 1),  # V -> mV
        -1 if current_a is None
        else int_ranged(mt, "current_battery", current_a * 1e2, -INT16_MAX, INT16_MAX),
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
        volts[0] = int_ranged(mt, "voltages[0]", voltage_v * 1e3, 0, UINT16_MAX - 1)  # V -> mV
    return mavlink.MAVLink_battery_status_message(
        battery_id, mavlink.MAV_BATTERY_FUNCTION_ALL, mavlink.MAV_BATTERY_TYPE_LIPO, INT16_MAX,
        volts,
        -1 if current_a is None
        else int_ranged(mt, "current_battery", current_a * 1e2, -INT16_MAX, INT16_MAX),  # cA
        -1 if consumed_mah is None
        else int_ranged(mt, "current_consumed", consumed_mah, 0, INT32_MAX),           # mAh
        -1 if energy_consumed_wh is None
        else int_ranged(mt, "energy_consumed", energy_consumed_wh * 36.0, 0, INT32_MAX),  # hJ
        _remaining_wire(mt, remaining_pct))


def encode_system_time(time_unix_s: float | None, time_boot_s: float):
    mt = "SYSTEM_TIME"
    unix_us = 0 if time_unix_s is None else round(ranged(mt, "time_unix_s", time_unix_s, 0,
                                                          2**63 / 1e6) * 1e6)
    return mavlink.MAVLink_system_time_message(unix_us, boot_ms(mt, time_boot_s))


def encode_home_position(lat_deg: float, lon_deg: float, alt_amsl_m: float,
                         north_m: float = 0.0, east_m: float = 0.0, down_m: float = 0.0,
                         time_boot_s: float = 0.0):
    mt = "HOME_POSITION"
    return mavlink.MAVLink_home_position_message(
        int_ranged(mt, "latitude", ranged(mt, "lat_deg", lat_deg, -90, 90) * 1e7,
                    -INT32_MAX, INT32_MAX),
        int_ranged(mt, "longitude", ranged(mt, "lon_deg", lon_deg, -180, 180) * 1e7,
                    -INT32_MAX, INT32_MAX),
        int_ranged(mt, "altitude", alt_amsl_m * 1e3, -INT32_MAX, INT32_MAX),
        finite(mt, "north_m", north_m), finite(mt, "east_m", east_m),
        finite(mt, "down_m", down_m), [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
        boot_us(mt, time_boot_s))


def encode_attitude_target(time_boot_s: float, bank_rad: float, thrust_norm: float, *,
                           target_system: int, target_component: int, type_mask: int,
                           pitch_rad: float = 0.0):
    """SET_ATTITUDE_TARGET: q from (roll = bank, pitch, yaw = 0), and a thrust.

    ``type_mask`` says which of them the receiver takes (``bridge.profiles``): ArduPlane's
    198 takes the roll alone (pitch and throttle left to TECS, ``thrust_norm`` unread), PX4's
    7 the whole quaternion and the thrust. Yaw is 0 in the quaternion, never the heading:
    ArduPlane would drive the rudder with it.
    """
    mt = "SET_ATTITUDE_TARGET"
    bank = ranged(mt, "bank_rad", bank_rad, -math.pi / 2, math.pi / 2)
    pitch = ranged(mt, "pitch_rad", pitch_rad, -math.pi / 2, math.pi / 2)
    q = euler_to_quat(bank, pitch, 0.0)
    return mavlink.MAVLink_set_attitude_target_message(
        boot_ms(mt, time_boot_s), target_system, target_component, type_mask, list(q),
        0.0, 0.0, 0.0, ranged(mt, "thrust_norm", thrust_norm, 0.0, 1.0))


def encode_command_long(target_system: int, target_component: int, command: int,
                        params: Sequence[float] = (), confirmation: int = 0):
    p = [float(x) for x in params] + [0.0] * (7 - len(params))
    if len(p) != 7:
        raise ValueError(f"COMMAND_LONG takes at most 7 params, got {len(params)}")
    return mavlink.MAVLink_command_long_message(target_system, target_component, command,
                                                confirmation, *p)


def encode_command_int(target_system: int, target_component: int, command: int, frame: int,
                       params: Sequence[float] = (), x: int = 0, y: int = 0, z: float = 0.0):
    """COMMAND_INT: params 1-4, x/y as integers (degE7 for a position), z a float (m)."""
    p = [float(v) for v in params] + [0.0] * (4 - len(params))
    if len(p) != 4:
        raise ValueError(f"COMMAND_INT takes at most 4 params, got {len(params)}")
    return mavlink.MAVLink_command_int_message(target_system, target_component, frame, command,
                                               0, 0, *p, int(x), int(y),
                                               finite("COMMAND_INT", "z", z))


def encode_change_altitude(target_system: int, target_component: int, height_m: float,
                           climb_rate_m_s: float = 0.0):
    """MAV_CMD_GUIDED_CHANGE_ALTITUDE (43001) as COMMAND_INT: ``z`` metres above home
    (MAV_FRAME_GLOBAL_RELATIVE_ALT), param3 the climb rate (0: the autopilot's own)."""
    h = ranged("COMMAND_INT", "height_m", height_m, 1.0, MAX_ALT_AMSL_M)
    return encode_command_int(target_system, target_component, MAV_CMD_GUIDED_CHANGE_ALTITUDE,
                              MAV_FRAME_GLOBAL_RELATIVE_ALT, (0.0, 0.0, climb_rate_m_s), z=h)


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
        interval_us = 1e6 / ranged("COMMAND_LONG", "rate_hz", rate_hz, 1e-6, 1e6)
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
    "COMMAND_INT": decode_command_int,
    "COMMAND_ACK": decode_command_ack,
    "GPS_GLOBAL_ORIGIN": decode_gps_global_origin,
    "DETECTION_FRAME": decode_detection_frame,
    "DETECTION": decode_detection,
}


def decode(msg):
    """The typed value of a message this codec knows, None for other types; FieldError if bad."""
    fn = DECODERS.get(msg.get_type())
    return None if fn is None else fn(msg)
