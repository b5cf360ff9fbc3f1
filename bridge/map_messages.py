"""What a ground station draws and sends about targets: the daemon's tracks on its map and the
"set ROI here" it points with (issue 13), in common.xml messages only.

- ``encode_tracking_geo_status``: CAMERA_TRACKING_GEO_STATUS (276), the primary track: where
  (degE7, AMSL metres), how well (1-sigma metres), its ground velocity, its distance from the
  camera and its course; ``tracking_status`` IDLE / ACTIVE / ERROR (lost).
- ``encode_track_adsb``: ADSB_VEHICLE (246), one a track. No common.xml message lists several
  tracked objects, and ADSB_VEHICLE is the one that QGroundControl (its ADSB vehicle manager),
  MAVProxy (its ``adsb`` module) and Mission Planner all draw on their maps, with a label: the
  callsign ``TRK1`` (``TRK1LOST`` when lost), a ground-vehicle emitter type, the course and
  speed, and ``tslc`` = seconds since the track's last detection. ICAO addresses are
  ``TRACK_ICAO_BASE + index``, in the 24-bit block no real transponder is given.
- ``decode_roi``: MAV_CMD_DO_SET_ROI_LOCATION (195, as COMMAND_LONG: param5/6/7 = lat, lon,
  alt; as COMMAND_INT: x/y degE7, z) and MAV_CMD_DO_SET_ROI_NONE (197), checked like every
  decode (a latitude outside +-90 deg, NaN or a longitude outside +-180 deg raises
  ``FieldError``).

Every ``encode_*`` checks its inputs as ``bridge.codec``'s do and returns a message object
ready for ``Link.send``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from bridge.commands import CommandInt, CommandLong
from bridge.dialect import fovtrack as mavlink
from bridge.fields import (
    MAX_ALT_AMSL_M,
    MAX_SPEED_M_S,
    MIN_ALT_AMSL_M,
    FieldError,
    finite,
    ranged,
)

MAV_CMD_DO_SET_ROI_LOCATION = mavlink.MAV_CMD_DO_SET_ROI_LOCATION      # 195
MAV_CMD_DO_SET_ROI_NONE = mavlink.MAV_CMD_DO_SET_ROI_NONE              # 197
ROI_COMMANDS = (MAV_CMD_DO_SET_ROI_LOCATION, MAV_CMD_DO_SET_ROI_NONE)
TRACKING_IDLE = mavlink.CAMERA_TRACKING_STATUS_FLAGS_IDLE               # 0
TRACKING_ACTIVE = mavlink.CAMERA_TRACKING_STATUS_FLAGS_ACTIVE           # 1
TRACKING_ERROR = mavlink.CAMERA_TRACKING_STATUS_FLAGS_ERROR             # 2: lost
TRACK_ICAO_BASE = 0xF10000            # + track index (1-based in the callsign, 0-based here)
TRACK_EMITTER = mavlink.ADSB_EMITTER_TYPE_SERVICE_SURFACE               # a ground vehicle
ADSB_FLAGS = (mavlink.ADSB_FLAGS_VALID_COORDS | mavlink.ADSB_FLAGS_VALID_ALTITUDE
              | mavlink.ADSB_FLAGS_VALID_HEADING | mavlink.ADSB_FLAGS_VALID_VELOCITY
              | mavlink.ADSB_FLAGS_VALID_CALLSIGN)
ADSB_ALTITUDE_GEOMETRIC = mavlink.ADSB_ALTITUDE_TYPE_GEOMETRIC
MAX_ACCURACY_M = 1e7                  # a 1-sigma beyond this is sent as unknown (NaN)


@dataclass(frozen=True)
class TrackFix:
    """One track as a ground station is told it: geodetic, 1-sigma radii, ground velocity."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    sigma_m: float             # position: sqrt(trace) of its 2x2 covariance
    vel_n_m_s: float
    vel_e_m_s: float
    vel_sigma_m_s: float       # velocity: likewise
    dist_m: float              # from the camera
    since_detection_s: float   # inf if never detected


def _e7(mt: str, name: str, deg: float, limit: float) -> int:
    return int(round(ranged(mt, name, deg, -limit, limit) * 1e7))


def _accuracy(mt: str, name: str, x: float) -> float:
    """A 1-sigma (>= 0); NaN ("unknown") past MAX_ACCURACY_M, infinite included."""
    if isinstance(x, (int, float)) and x == math.inf:
        return math.nan
    x = ranged(mt, name, x, 0.0, math.inf)
    return x if x <= MAX_ACCURACY_M else math.nan


def encode_tracking_geo_status(fix: TrackFix, status: int):
    mt = "CAMERA_TRACKING_GEO_STATUS"
    if status not in (TRACKING_IDLE, TRACKING_ACTIVE, TRACKING_ERROR):
        raise FieldError(mt, "tracking_status", status, "not IDLE, ACTIVE or ERROR")
    vn = ranged(mt, "vel_n", fix.vel_n_m_s, -MAX_SPEED_M_S, MAX_SPEED_M_S)
    ve = ranged(mt, "vel_e", fix.vel_e_m_s, -MAX_SPEED_M_S, MAX_SPEED_M_S)
    return mavlink.MAVLink_camera_tracking_geo_status_message(
        status, _e7(mt, "lat", fix.lat_deg, 90.0), _e7(mt, "lon", fix.lon_deg, 180.0),
        ranged(mt, "alt", fix.alt_amsl_m, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M),
        _accuracy(mt, "h_acc", fix.sigma_m), math.nan, vn, ve, 0.0,
        _accuracy(mt, "vel_acc", fix.vel_sigma_m_s), ranged(mt, "dist", fix.dist_m, 0.0, 1e7),
        math.atan2(ve, vn) if math.hypot(vn, ve) > 0.0 else math.nan, math.nan)


def track_callsign(index: int, lost: bool) -> str:
    """``TRK1`` .. ``TRK8``; ``TRK1LOST`` while lost (8 characters, ADSB_VEHICLE's most)."""
    return f"TRK{index + 1}" + ("LOST" if lost else "")


def encode_track_adsb(index: int, fix: TrackFix, lost: bool):
    """ADSB_VEHICLE for track ``index`` (0-based): geometric altitude in mm, course in cdeg,
    speed in cm/s, ``tslc`` the seconds since its last detection (255 at most, and never)."""
    mt = "ADSB_VEHICLE"
    if not 0 <= index < 0x10000:
        raise FieldError(mt, "ICAO_address", index, "a track index of 0 to 65535")
    vn = ranged(mt, "vel_n", fix.vel_n_m_s, -MAX_SPEED_M_S, MAX_SPEED_M_S)
    ve = ranged(mt, "vel_e", fix.vel_e_m_s, -MAX_SPEED_M_S, MAX_SPEED_M_S)
    course_cdeg = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000
    since = finite(mt, "tslc", min(fix.since_detection_s, 255.0))
    alt = ranged(mt, "altitude", fix.alt_amsl_m, MIN_ALT_AMSL_M, MAX_ALT_AMSL_M)
    return mavlink.MAVLink_adsb_vehicle_message(
        TRACK_ICAO_BASE + index, _e7(mt, "lat", fix.lat_deg, 90.0),
        _e7(mt, "lon", fix.lon_deg, 180.0), ADSB_ALTITUDE_GEOMETRIC, int(round(alt * 1e3)),
        course_cdeg, int(round(math.hypot(vn, ve) * 100.0)), 0,
        track_callsign(index, lost).encode("ascii"), TRACK_EMITTER, int(max(since, 0.0)),
        ADSB_FLAGS, 0)


@dataclass(frozen=True)
class Roi:
    """A decoded ROI command: ``location`` False is DO_SET_ROI_NONE (no position)."""

    location: bool
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    alt_m: float = math.nan          # as sent; the daemon tracks on the ground either way


def decode_roi(cmd: CommandLong | CommandInt) -> Roi | None:
    """The ROI of a COMMAND_LONG or COMMAND_INT; None if it is another command."""
    if cmd.command == MAV_CMD_DO_SET_ROI_NONE:
        return Roi(False)
    if cmd.command != MAV_CMD_DO_SET_ROI_LOCATION:
        return None
    mt = "COMMAND_INT" if isinstance(cmd, CommandInt) else "COMMAND_LONG"
    if isinstance(cmd, CommandInt):
        lat, lon, alt = cmd.x * 1e-7, cmd.y * 1e-7, cmd.z
    else:
        lat, lon, alt = cmd.params[4], cmd.params[5], cmd.params[6]
    return Roi(True, ranged(mt, "latitude", lat, -90.0, 90.0),
               ranged(mt, "longitude", lon, -180.0, 180.0),
               0.0 if math.isnan(alt) else finite(mt, "altitude", alt))
