"""The MAVLink identifiers the rest of the project needs, by name: components, vehicle and
autopilot types, mode flags, results, commands, frames, message ids (``MSG_ID``), the
autopilots' custom modes and SET_ATTITUDE_TARGET's type masks. They come from the dialect
(``bridge.dialect.fovtrack``), which nothing outside ``bridge`` imports; ``bridge.codec``
re-exports them.
"""

from __future__ import annotations

from bridge.dialect import fovtrack as mavlink

# a table of names, in the dialect's groups rather than sorted one a line
from bridge.dialect.fovtrack import (  # noqa: F401 (re-exported)
    MAV_COMP_ID_AUTOPILOT1, MAV_COMP_ID_CAMERA, MAV_COMP_ID_ONBOARD_COMPUTER, MAV_TYPE_FIXED_WING,
    MAV_TYPE_GCS, MAV_TYPE_ONBOARD_CONTROLLER, MAV_TYPE_CAMERA, MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4, MAV_AUTOPILOT_INVALID, MAV_MODE_FLAG_SAFETY_ARMED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, MAV_MODE_FLAG_GUIDED_ENABLED, MAV_STATE_ACTIVE,
    MAV_RESULT_ACCEPTED, MAV_RESULT_UNSUPPORTED, MAV_RESULT_DENIED, MAV_CMD_DO_SET_MODE,
    MAV_CMD_DO_CHANGE_SPEED, MAV_CMD_GUIDED_CHANGE_SPEED, MAV_CMD_GUIDED_CHANGE_ALTITUDE,
    MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV_CMD_SET_MESSAGE_INTERVAL, MAV_CMD_REQUEST_MESSAGE,
    MAV_PROTOCOL_CAPABILITY_MAVLINK2, MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
    MAV_MISSION_ACCEPTED, MAV_MISSION_TYPE_MISSION, MAV_SEVERITY_CRITICAL, MAV_SEVERITY_WARNING,
    MAV_SEVERITY_INFO,
    MAV_BATTERY_CHARGE_STATE_OK, MAV_BATTERY_CHARGE_STATE_LOW, MAV_BATTERY_CHARGE_STATE_CRITICAL,
    MAV_SYS_STATUS_SENSOR_3D_GYRO, MAV_SYS_STATUS_SENSOR_3D_ACCEL, MAV_SYS_STATUS_SENSOR_3D_MAG,
    MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE, MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE,
    MAV_SYS_STATUS_SENSOR_GPS, MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL,
    MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION, MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL,
    MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS, MAV_SYS_STATUS_GEOFENCE, MAV_SYS_STATUS_AHRS,
    MAV_SYS_STATUS_SENSOR_BATTERY,
)

# message name -> id: "HEARTBEAT" -> 0
MSG_ID = {cls.msgname: cls.id for cls in mavlink.mavlink_map.values()}

# ArduPlane custom modes (heartbeat custom_mode; DO_SET_MODE param2).
ARDUPLANE_MODE_RTL = 11
ARDUPLANE_MODE_LOITER = 12
ARDUPLANE_MODE_GUIDED = 15
# PX4 custom_mode packs main_mode in bits 16..23; OFFBOARD is main mode 6; AUTO (4) has the
# sub modes (bits 24..31) LOITER 3 ("Hold") and RTL 5 ("Return").
PX4_MAIN_MODE_OFFBOARD = 6
PX4_MAIN_MODE_AUTO = 4
PX4_AUTO_LOITER = 3
PX4_AUTO_RTL = 5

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
