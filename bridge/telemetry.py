"""Telemetry of common.xml: the vehicle's state as typed values with units in their names.

HEARTBEAT, ATTITUDE, GLOBAL_POSITION_INT, LOCAL_POSITION_NED, VFR_HUD, SYS_STATUS,
BATTERY_STATUS, SYSTEM_TIME, HOME_POSITION, GPS_GLOBAL_ORIGIN and ardupilotmega's WIND: a
frozen dataclass each, its ``decode_*`` and (but GPS_GLOBAL_ORIGIN, which only the vehicle
sends) its ``encode_*``. The rules are ``bridge.codec``'s, which re-exports them all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.dialect import fovtrack as mavlink
from bridge.enums import (
    MAV_AUTOPILOT_INVALID,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_STATE_ACTIVE,
    MAV_TYPE_GCS,
    MAV_TYPE_ONBOARD_CONTROLLER,
)
from bridge.fields import (
    INT16_MAX,
    INT32_MAX,
    MAX_ALT_AMSL_M,
    MAX_LOCAL_M,
    MAX_RATE_RAD_S,
    MAX_SPEED_M_S,
    MIN_ALT_AMSL_M,
    UINT16_MAX,
    WH_PER_HJ,
    FieldError,
    angle,
    boot_ms,
    boot_us,
    finite,
    int_ranged,
    ranged,
    wrap_pi,
)


# ---- values ---------------------------------------------------------------------------------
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
class Wind:
    """WIND (ardupilotmega 168): where the wind comes FROM (clockwise from north, [0, 360)),
    its horizontal speed and its vertical one."""

    from_deg: float
    speed_m_s: float
    speed_z_m_s: float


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
class TimeSync:
    """TIMESYNC (mavlink.io/en/services/timesync): a request carries the asker's time in ts1
    and tc1 = 0 (``tc1_s`` None); the answer carries it back in ts1 with the answerer's time
    in tc1 (the autopilots': nanoseconds since boot)."""

    tc1_s: float | None
    ts1_s: float


@dataclass(frozen=True)
class HomePosition:
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    north_m: float
    east_m: float
    down_m: float


@dataclass(frozen=True)
class GpsOrigin:
    """GPS_GLOBAL_ORIGIN: the geodetic point of the vehicle's local NED origin (EKF origin)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


# ---- decoders -------------------------------------------------------------------------------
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


def decode_wind(msg) -> Wind:
    """ArduPilot sends the direction in (-180, 180] (``atan2(-w_e, -w_n)``): given in [0, 360)."""
    mt = "WIND"
    return Wind(
        from_deg=ranged(mt, "direction", msg.direction, -360.0, 360.0) % 360.0,
        speed_m_s=ranged(mt, "speed", msg.speed, 0.0, MAX_SPEED_M_S),
        speed_z_m_s=ranged(mt, "speed_z", msg.speed_z, -MAX_SPEED_M_S, MAX_SPEED_M_S))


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


def decode_gps_global_origin(msg) -> GpsOrigin:
    mt = "GPS_GLOBAL_ORIGIN"
    lat, lon = msg.latitude * 1e-7, msg.longitude * 1e-7          # degE7 -> deg
    if not (-90.0 <= lat <= 90.0 and -180.0 <= lon <= 180.0):
        raise FieldError(mt, "latitude/longitude", (msg.latitude, msg.longitude), "off the globe")
    return GpsOrigin(lat, lon, ranged(mt, "altitude", msg.altitude * 1e-3, MIN_ALT_AMSL_M,
                                      MAX_ALT_AMSL_M))                     # mm -> m


# ---- encoders -------------------------------------------------------------------------------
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


def encode_wind(from_deg: float, speed_m_s: float, speed_z_m_s: float = 0.0):
    """``from_deg``: where the wind comes from, clockwise from north (sent in [0, 360))."""
    mt = "WIND"
    return mavlink.MAVLink_wind_message(
        finite(mt, "from_deg", from_deg) % 360.0,
        ranged(mt, "speed_m_s", speed_m_s, 0.0, MAX_SPEED_M_S),
        ranged(mt, "speed_z_m_s", speed_z_m_s, -MAX_SPEED_M_S, MAX_SPEED_M_S))


def _remaining_wire(mt: str, remaining_pct: float | None) -> int:
    return -1 if remaining_pct is None else int_ranged(mt, "battery_remaining", remaining_pct,
                                                        0, 100)


def encode_sys_status(voltage_v: float | None, current_a: float | None,
                      remaining_pct: float | None, present: int = 0, enabled: int | None = None,
                      health: int | None = None):
    """``present``, ``enabled``, ``health``: MAV_SYS_STATUS_* bits (enabled and health default
    to the present ones)."""
    mt = "SYS_STATUS"
    enabled = present if enabled is None else enabled
    health = present if health is None else health
    return mavlink.MAVLink_sys_status_message(
        present, enabled, health, 0,
        UINT16_MAX if voltage_v is None
        else int_ranged(mt, "voltage_battery", voltage_v * 1e3, 0, UINT16_MAX - 1),  # V -> mV
        -1 if current_a is None
        else int_ranged(mt, "current_battery", current_a * 1e2, -INT16_MAX, INT16_MAX),
        _remaining_wire(mt, remaining_pct), 0, 0, 0, 0, 0, 0)


def encode_battery_status(energy_consumed_wh: float | None, current_a: float | None,
                          consumed_mah: float | None, voltage_v: float | None,
                          remaining_pct: float | None = None, battery_id: int = 0,
                          charge_state: int = 0):
    """Pack voltage in cell 0, the other cells unused (common.xml's rule for unknown cells);
    ``charge_state`` a MAV_BATTERY_CHARGE_STATE (0: undefined).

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
        _remaining_wire(mt, remaining_pct), charge_state=charge_state)


def encode_statustext(severity: int, text: str):
    """A STATUSTEXT of one chunk: ``text`` (ASCII, at most 50 characters), a MAV_SEVERITY."""
    data = text.encode("ascii")
    if len(data) > 50:
        raise FieldError("STATUSTEXT", "text", text, "longer than 50 characters")
    return mavlink.MAVLink_statustext_message(severity, data)


def decode_timesync(msg) -> TimeSync:
    return TimeSync(tc1_s=msg.tc1 * 1e-9 if msg.tc1 else None, ts1_s=msg.ts1 * 1e-9)  # ns -> s


def encode_timesync(tc1_s: float | None, ts1_s: float):
    """A request (``tc1_s`` None) or the answer to one (``ts1_s`` the request's, given back)."""
    mt = "TIMESYNC"
    lim = 2**63 / 1e9
    tc1 = 0 if tc1_s is None else round(ranged(mt, "tc1_s", tc1_s, 0.0, lim) * 1e9)
    return mavlink.MAVLink_timesync_message(tc1, round(ranged(mt, "ts1_s", ts1_s, -lim, lim)
                                                       * 1e9))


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
