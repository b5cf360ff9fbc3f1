"""Commands of common.xml and their answers, as typed values with units in their names.

SET_ATTITUDE_TARGET, COMMAND_LONG, COMMAND_INT, COMMAND_ACK and REQUEST_DATA_STREAM (what
MAVProxy asks an ArduPilot for its stream rates with) decoded and encoded; the commands built on
them (change altitude, set message interval, request message); and what a
vehicle answers a ground station with (AUTOPILOT_VERSION, PARAM_VALUE, MISSION_COUNT,
MISSION_ACK). The rules are ``bridge.codec``'s, which re-exports them all.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from bridge.dialect import fovtrack as mavlink
from bridge.enums import (
    MAV_CMD_GUIDED_CHANGE_ALTITUDE,
    MAV_CMD_REQUEST_MESSAGE,
    MAV_CMD_SET_MESSAGE_INTERVAL,
    MAV_FRAME_GLOBAL_RELATIVE_ALT,
    MAV_MISSION_ACCEPTED,
    MAV_MISSION_TYPE_MISSION,
)
from bridge.fields import (
    MAX_ALT_AMSL_M,
    MAX_RATE_RAD_S,
    QUAT_NORM_TOL,
    FieldError,
    boot_ms,
    euler_to_quat,
    finite,
    quat_to_euler,
    ranged,
)


# ---- values ---------------------------------------------------------------------------------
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
class CommandAck:
    command: int
    result: int
    progress: int
    result_param2: int
    target_system: int
    target_component: int


@dataclass(frozen=True)
class DataStreamRequest:
    """REQUEST_DATA_STREAM: a MAV_DATA_STREAM group at ``rate_hz``, or stopped (``start``
    false)."""

    target_system: int
    target_component: int
    stream_id: int
    rate_hz: int
    start: bool


# ---- decoders -------------------------------------------------------------------------------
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


def decode_command_ack(msg) -> CommandAck:
    return CommandAck(msg.command, msg.result, msg.progress, msg.result_param2,
                      msg.target_system, msg.target_component)


def decode_request_data_stream(msg) -> DataStreamRequest:
    return DataStreamRequest(msg.target_system, msg.target_component, msg.req_stream_id,
                             msg.req_message_rate, msg.start_stop == 1)


# ---- encoders -------------------------------------------------------------------------------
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


def encode_request_data_stream(target_system: int, target_component: int, stream_id: int,
                               rate_hz: int, start: bool = True):
    return mavlink.MAVLink_request_data_stream_message(target_system, target_component,
                                                       stream_id, rate_hz, int(start))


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
