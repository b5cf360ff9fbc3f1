"""What the sim vehicle answers a ground station's handshakes with: a small read-only parameter
table (PARAM_REQUEST_LIST / _READ / PARAM_SET), the mission protocol with an empty mission and
MAVLink FTP with an empty file system (``ftp_reply``).

Pure functions from the request to the replies; ``sim_vehicle.server`` sends them on the link
the request came in on.
"""

from __future__ import annotations

from bridge import codec, ftp
from guidance.config import UavConfig

MAV_MISSION_UNSUPPORTED = 3            # common.xml; the codec does not name it


def param_table(system_id: int, uav: UavConfig, attitude_timeout_s: float, speedup: float,
                loiter_bank_deg: float) -> dict[str, float]:
    """The parameters a ground station reads. ARMING_CHECK 1 (all checks, ArduPilot's
    default): without it MAVProxy says "Arming checks disabled" when it sees the vehicle arm."""
    return {"SYSID_THISMAV": float(system_id), "ARMING_CHECK": 1.0,
            "GUIDED_TIMEOUT": attitude_timeout_s,
            "ROLL_LIMIT_DEG": uav.max_bank_deg, "AIRSPEED_MIN": uav.min_speed_m_s,
            "AIRSPEED_MAX": uav.max_speed_m_s, "SIM_SPEEDUP": speedup,
            "SIM_LOIT_BANK": loiter_bank_deg}


def param_replies(msg, mtype: str, params: dict[str, float]) -> list:
    """PARAM_VALUEs for a PARAM_REQUEST_LIST (all), _READ (by name or index) or PARAM_SET (the
    current value: the table is read-only); none for a name it does not have."""
    names = list(params)
    if mtype == "PARAM_REQUEST_LIST":
        wanted = names
    else:
        pid = msg.param_id.decode(errors="replace") if isinstance(msg.param_id, bytes) \
            else str(msg.param_id)
        pid = pid.rstrip("\x00")
        idx = getattr(msg, "param_index", -1)
        if mtype == "PARAM_REQUEST_READ" and idx is not None and 0 <= idx < len(names):
            pid = names[idx]
        wanted = [pid] if pid in params else []     # PARAM_SET: read-only, echo
    return [codec.encode_param_value(name, params[name], names.index(name), len(names))
            for name in wanted]


def mission_replies(msg, mtype: str, src: tuple[int, int]) -> list:
    """MISSION_REQUEST_LIST: a count of 0; MISSION_CLEAR_ALL and an empty MISSION_COUNT:
    accepted; a mission to upload: unsupported."""
    mission_type = getattr(msg, "mission_type", codec.MAV_MISSION_TYPE_MISSION)
    if mtype == "MISSION_REQUEST_LIST":
        return [codec.encode_mission_count(src[0], src[1], 0, mission_type)]
    ok = mtype == "MISSION_CLEAR_ALL" or msg.count == 0
    return [codec.encode_mission_ack(
        src[0], src[1], codec.MAV_MISSION_ACCEPTED if ok else MAV_MISSION_UNSUPPORTED,
        mission_type)]


# MAVLink FTP: an empty, read-only file system. A ground station that asks for a file
# (MAVProxy asks for @PARAM/param.pck before PARAM_REQUEST_LIST) is told at once that there is
# none, and falls back to the parameter protocol instead of timing out.
_NOT_FOUND = (ftp.OP_OPEN_FILE_RO, ftp.OP_LIST_DIRECTORY, ftp.OP_LIST_DIRECTORY_WITH_TIME,
              ftp.OP_CALC_FILE_CRC32, ftp.OP_REMOVE_FILE, ftp.OP_REMOVE_DIRECTORY,
              ftp.OP_TRUNCATE_FILE, ftp.OP_RENAME, ftp.OP_OPEN_FILE_WO)
_PROTECTED = (ftp.OP_CREATE_FILE, ftp.OP_CREATE_DIRECTORY)
_NO_SESSION = (ftp.OP_READ_FILE, ftp.OP_BURST_READ_FILE, ftp.OP_WRITE_FILE)


def ftp_reply(request: ftp.FtpOp) -> ftp.FtpOp | None:
    """The answer of a file system with no files: ACK to ending sessions; NAK FileNotFound to
    opening, listing, checksumming, removing or renaming anything, FileProtected to creating,
    InvalidSession to reading or writing (no session is ever open), UnknownCommand to an
    opcode FTP does not have. None for a reply (ACK / NAK) sent to us: nothing to answer."""
    op = request.opcode
    if op in (ftp.OP_ACK, ftp.OP_NAK):
        return None
    if op in (ftp.OP_TERMINATE_SESSION, ftp.OP_RESET_SESSIONS):
        return ftp.reply(request, ftp.OP_ACK)
    error = (ftp.ERR_FILE_NOT_FOUND if op in _NOT_FOUND else
             ftp.ERR_FILE_PROTECTED if op in _PROTECTED else
             ftp.ERR_INVALID_SESSION if op in _NO_SESSION else ftp.ERR_UNKNOWN_COMMAND)
    return ftp.nak(request, error)
