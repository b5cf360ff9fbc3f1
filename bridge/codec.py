"""Pure conversions between pymavlink message objects and typed values with units in their names.

One namespace (``from bridge import codec``) for the telemetry of common.xml and
ardupilotmega's WIND (``bridge.telemetry``), its commands and their answers
(``bridge.commands``) and the identifiers both use (``bridge.enums``), all re-exported here,
and ``decode``, the dispatch on a message's type. The camera's messages are in
``bridge.detections``, the shared field checks, quaternions and ``GeoOrigin`` in
``bridge.fields``, the autopilot profiles in ``bridge.profiles``. Wire units live in these
modules and nowhere else: degE7 (1e-7 deg), mm, cm/s, cdeg (0.01 deg), hJ (hectojoule,
36 hJ = 1 Wh), cA (0.01 A), mAh, mV, % and time_boot_ms / time_usec. Every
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

from collections.abc import Callable

from bridge.commands import (
    AttitudeTarget,
    CommandAck,
    CommandInt,
    CommandLong,
    DataStreamRequest,
    decode_command_ack,
    decode_command_int,
    decode_command_long,
    decode_request_data_stream,
    decode_set_attitude_target,
    encode_attitude_target,
    encode_autopilot_version,
    encode_change_altitude,
    encode_command_ack,
    encode_command_int,
    encode_command_long,
    encode_mission_ack,
    encode_mission_count,
    encode_param_value,
    encode_request_data_stream,
    encode_request_message,
    encode_set_message_interval,
)
from bridge.detections import decode_detection, decode_detection_frame
from bridge.enums import (
    ARDUPLANE_MODE_GUIDED,
    ARDUPLANE_MODE_LOITER,
    ARDUPLANE_MODE_RTL,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_INVALID,
    MAV_AUTOPILOT_PX4,
    MAV_BATTERY_CHARGE_STATE_CRITICAL,
    MAV_BATTERY_CHARGE_STATE_LOW,
    MAV_BATTERY_CHARGE_STATE_OK,
    MAV_CMD_DO_CHANGE_SPEED,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_GUIDED_CHANGE_ALTITUDE,
    MAV_CMD_GUIDED_CHANGE_SPEED,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_COMP_ID_AUTOPILOT1,
    MAV_COMP_ID_CAMERA,
    MAV_COMP_ID_ONBOARD_COMPUTER,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_TYPE_MISSION,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MAV_MODE_FLAG_GUIDED_ENABLED,
    MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_PROTOCOL_CAPABILITY_MAVLINK2,
    MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_UNSUPPORTED,
    MAV_SEVERITY_CRITICAL,
    MAV_SEVERITY_INFO,
    MAV_SEVERITY_WARNING,
    MAV_STATE_ACTIVE,
    MAV_SYS_STATUS_AHRS,
    MAV_SYS_STATUS_GEOFENCE,
    MAV_SYS_STATUS_SENSOR_3D_ACCEL,
    MAV_SYS_STATUS_SENSOR_3D_GYRO,
    MAV_SYS_STATUS_SENSOR_3D_MAG,
    MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE,
    MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL,
    MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION,
    MAV_SYS_STATUS_SENSOR_BATTERY,
    MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
    MAV_SYS_STATUS_SENSOR_GPS,
    MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS,
    MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL,
    MAV_TYPE_CAMERA,
    MAV_TYPE_FIXED_WING,
    MAV_TYPE_GCS,
    MAV_TYPE_ONBOARD_CONTROLLER,
    MSG_ID,
    PX4_AUTO_LOITER,
    PX4_AUTO_RTL,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODE_OFFBOARD,
    TYPE_MASK_ARDUPLANE,
    TYPE_MASK_PX4,
    TYPEMASK_ATTITUDE_IGNORE,
    TYPEMASK_BODY_RATES_IGNORE,
    TYPEMASK_THROTTLE_IGNORE,
)
from bridge.telemetry import (
    Attitude,
    Battery,
    GlobalPosition,
    GpsOrigin,
    Heartbeat,
    HomePosition,
    LocalPosition,
    SysStatus,
    SystemTime,
    TimeSync,
    VfrHud,
    Wind,
    decode_attitude,
    decode_battery_status,
    decode_global_position_int,
    decode_gps_global_origin,
    decode_heartbeat,
    decode_home_position,
    decode_local_position_ned,
    decode_sys_status,
    decode_system_time,
    decode_timesync,
    decode_vfr_hud,
    decode_wind,
    encode_attitude,
    encode_battery_status,
    encode_global_position_int,
    encode_heartbeat,
    encode_home_position,
    encode_local_position_ned,
    encode_statustext,
    encode_sys_status,
    encode_system_time,
    encode_timesync,
    encode_vfr_hud,
    encode_wind,
)

__all__ = [  # the codec's one namespace: from bridge import codec; codec.encode_heartbeat
    "MAV_COMP_ID_AUTOPILOT1", "MAV_COMP_ID_CAMERA", "MAV_COMP_ID_ONBOARD_COMPUTER",
    "MAV_TYPE_FIXED_WING", "MAV_TYPE_GCS", "MAV_TYPE_ONBOARD_CONTROLLER", "MAV_TYPE_CAMERA",
    "MAV_AUTOPILOT_ARDUPILOTMEGA", "MAV_AUTOPILOT_PX4", "MAV_AUTOPILOT_INVALID",
    "MAV_MODE_FLAG_SAFETY_ARMED", "MAV_MODE_FLAG_CUSTOM_MODE_ENABLED",
    "MAV_MODE_FLAG_GUIDED_ENABLED", "MAV_STATE_ACTIVE", "MAV_RESULT_ACCEPTED",
    "MAV_RESULT_UNSUPPORTED", "MAV_RESULT_DENIED", "MAV_CMD_DO_SET_MODE",
    "MAV_CMD_DO_CHANGE_SPEED", "MAV_CMD_GUIDED_CHANGE_SPEED", "MAV_CMD_GUIDED_CHANGE_ALTITUDE",
    "MAV_FRAME_GLOBAL_RELATIVE_ALT", "MAV_CMD_SET_MESSAGE_INTERVAL", "MAV_CMD_REQUEST_MESSAGE",
    "MAV_PROTOCOL_CAPABILITY_MAVLINK2", "MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET",
    "MAV_MISSION_ACCEPTED", "MAV_MISSION_TYPE_MISSION", "MSG_ID", "ARDUPLANE_MODE_LOITER",
    "ARDUPLANE_MODE_GUIDED", "ARDUPLANE_MODE_RTL", "PX4_MAIN_MODE_OFFBOARD", "PX4_MAIN_MODE_AUTO",
    "PX4_AUTO_LOITER", "PX4_AUTO_RTL", "MAV_SEVERITY_INFO",
    "TYPEMASK_BODY_RATES_IGNORE",
    "TYPEMASK_THROTTLE_IGNORE", "TYPEMASK_ATTITUDE_IGNORE", "TYPE_MASK_ARDUPLANE", "TYPE_MASK_PX4",
    "Heartbeat", "Attitude", "GlobalPosition", "LocalPosition", "VfrHud", "SysStatus", "Battery",
    "SystemTime", "HomePosition", "GpsOrigin", "decode_heartbeat", "decode_attitude",
    "decode_global_position_int", "decode_local_position_ned", "decode_vfr_hud",
    "decode_sys_status", "decode_battery_status", "decode_system_time", "decode_home_position",
    "decode_gps_global_origin", "encode_heartbeat", "encode_attitude",
    "encode_global_position_int", "encode_local_position_ned", "encode_vfr_hud",
    "encode_sys_status", "encode_battery_status", "encode_system_time", "encode_home_position",
    "encode_statustext", "MAV_SEVERITY_CRITICAL", "MAV_SEVERITY_WARNING",
    "MAV_BATTERY_CHARGE_STATE_OK", "MAV_BATTERY_CHARGE_STATE_LOW",
    "MAV_BATTERY_CHARGE_STATE_CRITICAL", "MAV_SYS_STATUS_SENSOR_3D_GYRO",
    "MAV_SYS_STATUS_SENSOR_3D_ACCEL", "MAV_SYS_STATUS_SENSOR_3D_MAG",
    "MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE", "MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE",
    "MAV_SYS_STATUS_SENSOR_GPS", "MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL",
    "MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION", "MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL",
    "MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS", "MAV_SYS_STATUS_GEOFENCE", "MAV_SYS_STATUS_AHRS",
    "MAV_SYS_STATUS_SENSOR_BATTERY",
    "AttitudeTarget", "CommandLong", "CommandInt", "CommandAck", "decode_set_attitude_target",
    "decode_command_long", "decode_command_int", "decode_command_ack", "encode_attitude_target",
    "encode_command_long", "encode_command_int", "encode_change_altitude", "encode_command_ack",
    "encode_set_message_interval", "encode_request_message", "encode_autopilot_version",
    "encode_param_value", "encode_mission_count", "encode_mission_ack",
    "DataStreamRequest", "decode_request_data_stream", "encode_request_data_stream",
    "TimeSync", "decode_timesync", "encode_timesync", "Wind", "decode_wind", "encode_wind",
    "DECODERS", "decode",
]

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
    "TIMESYNC": decode_timesync,
    "HOME_POSITION": decode_home_position,
    "WIND": decode_wind,
    "SET_ATTITUDE_TARGET": decode_set_attitude_target,
    "COMMAND_LONG": decode_command_long,
    "COMMAND_INT": decode_command_int,
    "COMMAND_ACK": decode_command_ack,
    "REQUEST_DATA_STREAM": decode_request_data_stream,
    "GPS_GLOBAL_ORIGIN": decode_gps_global_origin,
    "DETECTION_FRAME": decode_detection_frame,
    "DETECTION": decode_detection,
}


def decode(msg):
    """The typed value of a message this codec knows, None for other types; FieldError if bad."""
    fn = DECODERS.get(msg.get_type())
    return None if fn is None else fn(msg)
