"""The sim vehicle's telemetry: which messages it streams, how often, and each one built from
the world's state at a tick (``sim_vehicle.server`` decides when and sends them).

Default periods are the SPEC's ("Vehicle to daemon"), in microseconds of vehicle time; a peer
changes them with MAV_CMD_SET_MESSAGE_INTERVAL. The heartbeats say what an ArduPlane in GUIDED
(or LOITER) says, and the camera component's what a MAVLink camera says.
"""

from __future__ import annotations

import math

from bridge import codec, fields
from sim_vehicle.vehicle import GUIDED, SimWorld

# Telemetry and its default period in microseconds of vehicle time (SPEC, "Vehicle to daemon")
DEFAULT_PERIOD_US = {
    "HEARTBEAT": 1_000_000, "ATTITUDE": 50_000, "GLOBAL_POSITION_INT": 100_000,
    "LOCAL_POSITION_NED": 100_000, "VFR_HUD": 250_000, "SYS_STATUS": 1_000_000,
    "BATTERY_STATUS": 500_000, "SYSTEM_TIME": 1_000_000, "HOME_POSITION": 10_000_000,
}
FIRST_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED")            # sent before the frame
LATER_STREAMS = tuple(n for n in DEFAULT_PERIOD_US if n not in FIRST_STREAMS)
STREAMS_BY_ID = {codec.MSG_ID[name]: name for name in DEFAULT_PERIOD_US}


def telemetry(name: str, w: SimWorld, origin: fields.GeoOrigin, mode: str,
              throttle_norm: float, t: float) -> list:
    """The messages of stream ``name`` at vehicle time ``t``: the world's state, the autopilot's
    ``mode`` (HEARTBEAT) and the throttle VFR_HUD reports."""
    u = w.uav
    alt_amsl = origin.alt_amsl_m + w.altitude_m
    vn, ve = u.speed_m_s * math.cos(u.heading_rad), u.speed_m_s * math.sin(u.heading_rad)
    hdg_deg = math.degrees(u.heading_rad) % 360.0
    b = w.battery
    if name == "HEARTBEAT":
        return [heartbeat(mode)]
    if name == "ATTITUDE":
        yaw_rate = 9.80665 * math.tan(u.bank_rad) / u.speed_m_s      # g tan(phi) / V
        return [codec.encode_attitude(t, u.bank_rad, 0.0, u.heading_rad, 0.0, 0.0,
                                      yaw_rate)]
    if name == "GLOBAL_POSITION_INT":
        lat, lon, _ = origin.to_geodetic(u.north_m, u.east_m, -w.altitude_m)
        return [codec.encode_global_position_int(t, lat, lon, alt_amsl, w.altitude_m, vn,
                                                 ve, 0.0, hdg_deg)]
    if name == "LOCAL_POSITION_NED":
        return [codec.encode_local_position_ned(t, u.north_m, u.east_m, -w.altitude_m, vn,
                                                ve, 0.0)]
    if name == "VFR_HUD":
        return [codec.encode_vfr_hud(u.speed_m_s, u.speed_m_s, hdg_deg, throttle_norm,
                                     alt_amsl, 0.0)]
    if name == "SYS_STATUS":
        return [codec.encode_sys_status(b.voltage_v, b.current_a, b.remaining_pct)]
    if name == "BATTERY_STATUS":
        return [codec.encode_battery_status(b.energy_wh, b.current_a, b.consumed_mah,
                                            b.voltage_v, b.remaining_pct)]
    if name == "SYSTEM_TIME":
        return [codec.encode_system_time(None, t)]
    if name == "HOME_POSITION":
        o = origin
        return [codec.encode_home_position(o.lat_deg, o.lon_deg, o.alt_amsl_m,
                                           time_boot_s=t)]
    raise KeyError(name)


def heartbeat(mode: str):
    """The vehicle's HEARTBEAT: a fixed wing ArduPlane, armed, in GUIDED or LOITER."""
    custom = codec.ARDUPLANE_MODE_GUIDED if mode == GUIDED else codec.ARDUPLANE_MODE_LOITER
    base = (codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | codec.MAV_MODE_FLAG_SAFETY_ARMED
            | codec.MAV_MODE_FLAG_GUIDED_ENABLED)
    return codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING,
                                  codec.MAV_AUTOPILOT_ARDUPILOTMEGA, base, custom)


def camera_heartbeat():
    return codec.encode_heartbeat(codec.MAV_TYPE_CAMERA, codec.MAV_AUTOPILOT_INVALID, 0, 0)
