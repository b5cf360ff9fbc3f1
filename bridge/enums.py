"""The MAVLink identifiers the rest of the project needs, by name: components, vehicle and
autopilot types, mode flags, results, commands, frames, message ids (``MSG_ID``), the
autopilots' custom modes and SET_ATTITUDE_TARGET's type masks. They come from the dialect
(``bridge.dialect.fovtrack``), which nothing outside ``bridge`` imports; ``bridge.codec``
re-exports them.
"""

from __future__ import annotations

from bridge.dialect import fovtrack as mavlink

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
MAV_SEVERITY_CRITICAL = mavlink.MAV_SEVERITY_CRITICAL              # 2
MAV_SEVERITY_WARNING = mavlink.MAV_SEVERITY_WARNING                # 4
MAV_BATTERY_CHARGE_STATE_OK = mavlink.MAV_BATTERY_CHARGE_STATE_OK  # 1
MAV_BATTERY_CHARGE_STATE_LOW = mavlink.MAV_BATTERY_CHARGE_STATE_LOW
MAV_BATTERY_CHARGE_STATE_CRITICAL = mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
# SYS_STATUS onboard_control_sensors_* bits
MAV_SYS_STATUS_SENSOR_3D_GYRO = mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
MAV_SYS_STATUS_SENSOR_3D_ACCEL = mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
MAV_SYS_STATUS_SENSOR_3D_MAG = mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE = mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE = mavlink.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE
MAV_SYS_STATUS_SENSOR_GPS = mavlink.MAV_SYS_STATUS_SENSOR_GPS
MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL = mavlink.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION = \
    mavlink.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION
MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL = mavlink.MAV_SYS_STATUS_SENSOR_Z_ALTITUDE_CONTROL
MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS = mavlink.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
MAV_SYS_STATUS_GEOFENCE = mavlink.MAV_SYS_STATUS_GEOFENCE
MAV_SYS_STATUS_AHRS = mavlink.MAV_SYS_STATUS_AHRS
MAV_SYS_STATUS_SENSOR_BATTERY = mavlink.MAV_SYS_STATUS_SENSOR_BATTERY

# ArduPlane custom modes (heartbeat custom_mode; DO_SET_MODE param2).
ARDUPLANE_MODE_RTL = 11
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
