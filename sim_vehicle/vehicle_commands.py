"""What the sim vehicle does with a COMMAND_LONG or COMMAND_INT addressed to it, and the result
its COMMAND_ACK carries (``sim_vehicle.server`` sends the ACK and any reply on the link the
command came on).

COMMAND_LONG: REQUEST_MESSAGE (AUTOPILOT_VERSION or one of the streams) and
REQUEST_AUTOPILOT_CAPABILITIES, SET_MESSAGE_INTERVAL (the asking link's rate only), DO_SET_MODE
to GUIDED, LOITER or RTL, GUIDED_CHANGE_SPEED and DO_CHANGE_SPEED, COMPONENT_ARM_DISARM (arm
only: it is flying); COMMAND_INT: GUIDED_CHANGE_ALTITUDE above home. Anything else is
UNSUPPORTED, but acknowledged.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable

from bridge import codec
from sim_vehicle.streams import STREAMS_BY_ID, StreamRates
from sim_vehicle.vehicle import GUIDED, LOITER, RTL, Autopilot

log = logging.getLogger("sim-vehicle")

# common.xml numbers the codec does not name
MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES = 520
MAV_CMD_COMPONENT_ARM_DISARM = 400
FIRMWARE_VERSION = (0 << 24) | (1 << 16) | (0 << 8) | 255     # 0.1.0 official
CAPABILITIES = (codec.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | codec.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET)
MODES = {codec.ARDUPLANE_MODE_GUIDED: GUIDED, codec.ARDUPLANE_MODE_LOITER: LOITER,
         codec.ARDUPLANE_MODE_RTL: RTL}


def command_long(cmd: codec.CommandLong, ap: Autopilot, t_s: float, rates: StreamRates,
                 telemetry: Callable[[str], list], uid: int) -> tuple[int, list]:
    """The MAV_RESULT of ``cmd`` and the messages that answer it besides the ACK; the
    autopilot ``ap`` and the link's ``rates`` changed as it says. ``telemetry(name)``: a
    stream's messages now; ``uid``: AUTOPILOT_VERSION's."""
    p = cmd.params
    res = codec.MAV_RESULT_UNSUPPORTED
    extra: list = []
    if cmd.command in (codec.MAV_CMD_REQUEST_MESSAGE, MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES):
        msg_id = (codec.MSG_ID["AUTOPILOT_VERSION"]
                  if cmd.command == MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES else _int(p[0]))
        if msg_id == codec.MSG_ID["AUTOPILOT_VERSION"]:
            extra = [codec.encode_autopilot_version(CAPABILITIES, FIRMWARE_VERSION, uid=uid)]
            res = codec.MAV_RESULT_ACCEPTED
        elif msg_id in STREAMS_BY_ID:
            extra = telemetry(STREAMS_BY_ID[msg_id])
            res = codec.MAV_RESULT_ACCEPTED
    elif cmd.command == codec.MAV_CMD_SET_MESSAGE_INTERVAL:
        name, interval_us = STREAMS_BY_ID.get(_int(p[0])), p[1]
        if name is not None and math.isfinite(interval_us):
            rates.set_interval(name, interval_us)          # this link's rate only
            res = codec.MAV_RESULT_ACCEPTED
    elif cmd.command == codec.MAV_CMD_DO_SET_MODE:
        mode = MODES.get(_int(p[1]))
        if mode is not None and _int(p[0]) & codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            if mode != ap.mode:
                log.info("t=%.2f s: mode %s", t_s, mode)
            if mode == RTL:
                ap.enter_rtl()
            ap.mode = mode
            if mode == GUIDED:
                ap.last_target_s = t_s
            res = codec.MAV_RESULT_ACCEPTED
        else:
            res = codec.MAV_RESULT_DENIED
    elif cmd.command in (codec.MAV_CMD_GUIDED_CHANGE_SPEED, codec.MAV_CMD_DO_CHANGE_SPEED):
        slew = p[2] if cmd.command == codec.MAV_CMD_GUIDED_CHANGE_SPEED else 0.0
        ok = math.isfinite(p[1]) and ap.set_speed(p[1], slew)
        res = codec.MAV_RESULT_ACCEPTED if ok else codec.MAV_RESULT_DENIED
    elif cmd.command == MAV_CMD_COMPONENT_ARM_DISARM:
        res = codec.MAV_RESULT_ACCEPTED if p[0] == 1 else codec.MAV_RESULT_DENIED  # flying
    return res, extra


def command_int(cmd: codec.CommandInt, ap: Autopilot, t_s: float, altitude_m: float) -> int:
    """COMMAND_INT's MAV_RESULT: GUIDED_CHANGE_ALTITUDE (above home); else UNSUPPORTED."""
    if cmd.command != codec.MAV_CMD_GUIDED_CHANGE_ALTITUDE:
        return codec.MAV_RESULT_UNSUPPORTED
    ok = cmd.frame == codec.MAV_FRAME_GLOBAL_RELATIVE_ALT and ap.set_altitude(cmd.z)
    if not ok:
        log.info("t=%.2f s: refused CHANGE_ALTITUDE to %.1f m (frame %d): this sim flies at "
                 "%.1f m above home, in GUIDED", t_s, cmd.z, cmd.frame, altitude_m)
    return codec.MAV_RESULT_ACCEPTED if ok else codec.MAV_RESULT_DENIED


def _int(x: float) -> int:
    return int(x) if math.isfinite(x) else -1
