"""The sim vehicle's telemetry: which messages it streams, how often, and each one built from
the world's state at a tick (``sim_vehicle.server`` decides when and sends them).

Default periods are the SPEC's ("Vehicle to daemon"), in microseconds of vehicle time. Each link
has its own schedule (``StreamRates``), as ArduPilot keeps one per MAVLink channel: a peer changes
the rates of the link it asked on only, with MAV_CMD_SET_MESSAGE_INTERVAL (one message) or
REQUEST_DATA_STREAM (ArduPlane's groups, ``DATA_STREAMS``), so a ground station on ``--out`` that
turns a stream off turns it off for itself, not for the daemon. The heartbeats say what an
ArduPlane in GUIDED (or LOITER, or RTL) says (armed and ACTIVE; disarmed and STANDBY while the
clock waits to start, with ``waiting_text`` now and then), and the camera component's what a
MAVLink camera says.

SYS_STATUS says which sensors and controls the sim has (``SENSORS``: all present, enabled and
healthy, the battery unhealthy once low, as ArduPilot clears it on a battery failsafe), and
the geofence healthy but absent: ArduPilot's "not breached" default, which MAVProxy reads (it
says "fence breach" on a SYS_STATUS whose geofence health bit is clear, fence or none).
BATTERY_STATUS carries the battery's level as its charge_state.

In wind the messages say what ArduPlane's say: the velocities of GLOBAL_POSITION_INT and
LOCAL_POSITION_NED are over the ground (air velocity plus wind), VFR_HUD has the airspeed and
the ground speed apart, every heading is the body's yaw (the air heading, not the course), and
WIND (ardupilotmega 168, in EXTRA3 as ArduPlane files it, 1 Hz) the world's wind: where it
comes from and its speed (the truth: the sim's estimate is perfect).
"""

from __future__ import annotations

import math

from bridge import codec, fields
from bridge.dialect import fovtrack
from guidance.models.wind import wind_from
from sim_vehicle.vehicle import CRITICAL, GUIDED, LOW, OK, RTL, SimWorld

# Telemetry and its default period in microseconds of vehicle time (SPEC, "Vehicle to daemon")
DEFAULT_PERIOD_US = {
    "HEARTBEAT": 1_000_000, "ATTITUDE": 50_000, "GLOBAL_POSITION_INT": 100_000,
    "LOCAL_POSITION_NED": 100_000, "VFR_HUD": 250_000, "SYS_STATUS": 1_000_000,
    "BATTERY_STATUS": 500_000, "SYSTEM_TIME": 1_000_000, "HOME_POSITION": 10_000_000,
    "WIND": 1_000_000,
}
FIRST_STREAMS = ("ATTITUDE", "LOCAL_POSITION_NED")            # sent before the frame
LATER_STREAMS = tuple(n for n in DEFAULT_PERIOD_US if n not in FIRST_STREAMS)
STREAMS_BY_ID = {codec.MSG_ID[name]: name for name in DEFAULT_PERIOD_US}
MIN_PERIOD_US = 20_000                                        # at most 50 Hz, the tick rate
# REQUEST_DATA_STREAM's groups (MAV_DATA_STREAM) and the messages here that ArduPlane files in
# them; MAV_DATA_STREAM_ALL (0) is all of them. HEARTBEAT and HOME_POSITION are in none.
MAV_DATA_STREAM_ALL = 0
DATA_STREAMS = {
    2: ("SYS_STATUS",),                                       # EXTENDED_STATUS
    6: ("GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"),         # POSITION
    10: ("ATTITUDE",),                                        # EXTRA1
    11: ("VFR_HUD",),                                         # EXTRA2
    12: ("SYSTEM_TIME", "BATTERY_STATUS", "WIND"),            # EXTRA3
}
# SYS_STATUS: what the sim has (its truth stands for every sensor), present and enabled
SENSORS = (codec.MAV_SYS_STATUS_SENSOR_3D_GYRO | codec.MAV_SYS_STATUS_SENSOR_3D_ACCEL
           | codec.MAV_SYS_STATUS_SENSOR_3D_MAG | codec.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
           | codec.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE | codec.MAV_SYS_STATUS_SENSOR_GPS
           | codec.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
           | codec.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
           | codec.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
           | codec.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | codec.MAV_SYS_STATUS_AHRS
           | codec.MAV_SYS_STATUS_SENSOR_BATTERY)
CHARGE_STATE = {OK: codec.MAV_BATTERY_CHARGE_STATE_OK, LOW: codec.MAV_BATTERY_CHARGE_STATE_LOW,
                CRITICAL: codec.MAV_BATTERY_CHARGE_STATE_CRITICAL}


def sensor_health(battery_level: str) -> int:
    """SYS_STATUS health bits: every sensor of ``SENSORS`` but a low or critical battery, and
    the geofence's (see the module)."""
    health = SENSORS | codec.MAV_SYS_STATUS_GEOFENCE
    if battery_level != OK:
        health &= ~codec.MAV_SYS_STATUS_SENSOR_BATTERY
    return health


class StreamRates:
    """One link's telemetry schedule: each stream's period (None: stopped) and when it is next
    due, in microseconds of vehicle time. Pure: the server asks ``due`` every tick."""

    def __init__(self):
        self.period_us: dict[str, int | None] = dict(DEFAULT_PERIOD_US)
        self.next_due_us = {name: 0 for name in DEFAULT_PERIOD_US}

    def set_interval(self, name: str, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL: -1 (any negative) stops ``name``, 0 restores its
        default, else every ``interval_us`` (at most 50 Hz)."""
        if interval_us < 0:
            self.period_us[name] = None
        elif interval_us == 0:
            self.period_us[name] = DEFAULT_PERIOD_US[name]
        else:
            self.period_us[name] = max(round(interval_us), MIN_PERIOD_US)

    def set_data_stream(self, stream_id: int, rate_hz: int, start: bool) -> bool:
        """REQUEST_DATA_STREAM: the group's messages at ``rate_hz`` (capped at 50 Hz), stopped
        with ``start`` false or a rate of 0, as ArduPilot does; False for a group with none of
        our messages."""
        names = (tuple(n for group in DATA_STREAMS.values() for n in group)
                 if stream_id == MAV_DATA_STREAM_ALL else DATA_STREAMS.get(stream_id))
        if not names:
            return False
        for name in names:
            self.period_us[name] = (max(round(1e6 / rate_hz), MIN_PERIOD_US)
                                    if start and rate_hz > 0 else None)
        return True

    def restart(self) -> None:
        """Every stream due at once, on a clock that starts again at 0 (the vehicle's, after
        the wait on wall time); the periods stay as the link asked."""
        self.next_due_us = {name: 0 for name in DEFAULT_PERIOD_US}

    def due(self, name: str, tick_us: int) -> bool:
        """True if ``name`` is due at ``tick_us`` (then its next time is set): on the grid of
        its period, or a period from now after a late tick."""
        period = self.period_us[name]
        if period is None or tick_us < self.next_due_us[name]:
            return False
        nxt = self.next_due_us[name] + period
        self.next_due_us[name] = nxt if nxt > tick_us else tick_us + period
        return True


def telemetry(name: str, w: SimWorld, origin: fields.GeoOrigin, mode: str,
              throttle_norm: float, t: float, battery_level: str = OK,
              waiting: bool = False) -> list:
    """The messages of stream ``name`` at vehicle time ``t``: the world's state, the autopilot's
    ``mode`` (HEARTBEAT), the throttle VFR_HUD reports and the battery's level; ``waiting``:
    the clock has not started (the heartbeat says STANDBY)."""
    u = w.uav
    alt_amsl = origin.alt_amsl_m + w.altitude_m
    vn, ve = w.ground_velocity_ne_m_s                      # v = V (cos, sin)(theta) + wind
    hdg_deg = math.degrees(u.heading_rad) % 360.0          # the body's yaw, not the course
    b = w.battery
    if name == "HEARTBEAT":
        return [heartbeat(mode, waiting)]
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
        return [codec.encode_vfr_hud(u.speed_m_s, math.hypot(vn, ve), hdg_deg, throttle_norm,
                                     alt_amsl, 0.0)]
    if name == "SYS_STATUS":
        return [codec.encode_sys_status(b.voltage_v, b.current_a, b.remaining_pct, SENSORS,
                                        SENSORS, sensor_health(battery_level))]
    if name == "BATTERY_STATUS":
        return [codec.encode_battery_status(b.energy_wh, b.current_a, b.consumed_mah,
                                            b.voltage_v, b.remaining_pct,
                                            charge_state=CHARGE_STATE[battery_level])]
    if name == "SYSTEM_TIME":
        return [codec.encode_system_time(None, t)]
    if name == "WIND":
        speed, from_rad = wind_from(w.air.wind_ne_m_s)
        return [codec.encode_wind(math.degrees(from_rad), speed, 0.0)]
    if name == "HOME_POSITION":
        o = origin
        return [codec.encode_home_position(o.lat_deg, o.lon_deg, o.alt_amsl_m,
                                           time_boot_s=t)]
    raise KeyError(name)


def heartbeat(mode: str, waiting: bool = False):
    """The vehicle's HEARTBEAT: a fixed wing ArduPlane in GUIDED, LOITER or RTL; armed and
    ACTIVE, or while its clock waits to start disarmed and STANDBY, as ArduPilot on the ground
    (a ground station that connects first then reads the parameters before it sees the arming:
    MAVProxy checks ARMING_CHECK then)."""
    custom = codec.ARDUPLANE_MODE_GUIDED if mode == GUIDED else \
        codec.ARDUPLANE_MODE_RTL if mode == RTL else codec.ARDUPLANE_MODE_LOITER
    base = codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | codec.MAV_MODE_FLAG_GUIDED_ENABLED
    if not waiting:
        base |= codec.MAV_MODE_FLAG_SAFETY_ARMED
    return codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING,
                                  codec.MAV_AUTOPILOT_ARDUPILOTMEGA, base, custom,
                                  fovtrack.MAV_STATE_STANDBY if waiting else
                                  codec.MAV_STATE_ACTIVE)


def waiting_text(start: str):
    """The STATUSTEXT (INFO) a ground station sees while the clock waits for ``start``."""
    who = "an onboard controller" if start == "controller" else "a peer"
    return codec.encode_statustext(fovtrack.MAV_SEVERITY_INFO,
                                   f"Clock waits for {who}'s heartbeat")


def camera_heartbeat():
    return codec.encode_heartbeat(codec.MAV_TYPE_CAMERA, codec.MAV_AUTOPILOT_INVALID, 0, 0)
