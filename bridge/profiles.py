"""Autopilot profiles: how ArduPlane (GUIDED) and PX4 (OFFBOARD) read what the daemon sends.

``AutopilotProfile`` holds the mode, type_mask and speed command of one autopilot family;
``arduplane_axes`` / ``px4_axes`` say which parts of a SET_ATTITUDE_TARGET each one obeys
(facts in the project's AUTOPILOTS notes; check them against the firmware a user names).
"""

from __future__ import annotations

from dataclasses import dataclass

from bridge import enums
from bridge.codec import (
    ARDUPLANE_MODE_GUIDED,
    MAV_AUTOPILOT_ARDUPILOTMEGA,
    MAV_AUTOPILOT_PX4,
    MAV_CMD_DO_SET_MODE,
    MAV_CMD_GUIDED_CHANGE_SPEED,
    MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
    MSG_ID,
    PX4_MAIN_MODE_OFFBOARD,
    TYPE_MASK_ARDUPLANE,
    TYPE_MASK_PX4,
    TYPEMASK_ATTITUDE_IGNORE,
    TYPEMASK_THROTTLE_IGNORE,
    Heartbeat,
    encode_change_altitude,
    encode_command_long,
    encode_request_message,
    encode_set_message_interval,
)
from bridge.fields import MAX_SPEED_M_S, ranged


@dataclass(frozen=True)
class AxesUsed:
    """Which parts of a SET_ATTITUDE_TARGET a receiver takes."""

    roll: bool
    pitch: bool
    yaw: bool
    throttle: bool


def arduplane_axes(type_mask: int) -> AxesUsed:
    """ArduPlane's reading of type_mask (GUIDED): invert, then rate bits select Euler angles."""
    inv = (type_mask ^ 0xFF) & 0xFF
    att = inv & 0b10000111
    all_angles = att == 0b10000000
    return AxesUsed(roll=bool(att & 0b10000001) or all_angles,
                    pitch=bool(att & 0b10000010) or all_angles,
                    yaw=bool(att & 0b10000100) or all_angles,
                    throttle=bool(inv & 0b01000000))


def px4_axes(type_mask: int) -> AxesUsed:
    """PX4's (standard) reading: the whole quaternion unless bit 128, thrust unless bit 64."""
    att = not type_mask & TYPEMASK_ATTITUDE_IGNORE
    return AxesUsed(roll=att, pitch=att, yaw=att, throttle=not type_mask & TYPEMASK_THROTTLE_IGNORE)


@dataclass(frozen=True)
class AutopilotProfile:
    """One autopilot family as data, read by the daemon's one mode state machine
    (``guidance.handover``) and its command stream (facts from AUTOPILOTS.md and the two
    SITL autopilots' READMEs; check them against the firmware a user names).

    - ``mode_base``/``mode_custom``/``mode_sub``: MAV_CMD_DO_SET_MODE param1/2/3 for the mode
      that obeys SET_ATTITUDE_TARGET; the heartbeat shows that mode when ``custom_mode &
      heartbeat_mode_mask == heartbeat_mode``;
    - ``type_mask``: what of SET_ATTITUDE_TARGET the autopilot takes;
    - ``speed_height``: who holds airspeed and height. ``"autopilot"``: the autopilot's own
      loops (ArduPlane's TECS), given the planned airspeed as ``speed_command`` and the
      mission height as MAV_CMD_GUIDED_CHANGE_ALTITUDE when ``altitude_command``; the daemon
      sends no pitch and no throttle. ``"daemon"``: the autopilot takes pitch and thrust as
      they are (PX4's fixed-wing OFFBOARD attitude mode), so the daemon closes both loops
      itself (``guidance.speed_height``);
    - ``prestream_s``: vehicle seconds of setpoints before asking for the mode (PX4 refuses
      OFFBOARD without them);
    - ``stream_outside_mode``: keep the setpoint stream when the pilot has taken the vehicle
      out of the mode (PX4 can only be switched back to OFFBOARD while setpoints flow; it
      does not fly them outside OFFBOARD). ArduPlane gets nothing outside GUIDED.
    """

    name: str
    autopilot: int
    type_mask: int
    mode_base: int
    mode_custom: int
    mode_sub: int
    heartbeat_mode: int
    heartbeat_mode_mask: int
    speed_height: str
    speed_command: int | None
    altitude_command: bool
    prestream_s: float
    stream_outside_mode: bool
    # MAV_CMD_DO_SET_MODE param1..3 of the autopilot's own modes a lost target or a ROI NONE
    # hands the vehicle to (``guidance.operator``): "rtl" and "loiter"
    own_modes: tuple = ()

    def in_control_mode(self, hb: Heartbeat) -> bool:
        return (hb.autopilot == self.autopilot
                and hb.custom_mode & self.heartbeat_mode_mask == self.heartbeat_mode)

    def set_mode(self, target_system: int, target_component: int):
        return encode_command_long(target_system, target_component, MAV_CMD_DO_SET_MODE,
                                   (self.mode_base, self.mode_custom, self.mode_sub))

    def set_own_mode(self, target_system: int, target_component: int, which: str):
        """MAV_CMD_DO_SET_MODE for the autopilot's own ``which`` ("rtl", "loiter")."""
        return encode_command_long(target_system, target_component, MAV_CMD_DO_SET_MODE,
                                   dict(self.own_modes)[which])

    def change_speed(self, target_system: int, target_component: int, airspeed_m_s: float,
                     slew_m_s2: float = 0.0):
        """ArduPlane: MAV_CMD_GUIDED_CHANGE_SPEED (0 = airspeed, m/s, slew m/s^2; repeating
        the same value does nothing). PX4: MAV_CMD_DO_CHANGE_SPEED (0 = airspeed, m/s,
        throttle -1 = no change)."""
        v = ranged("COMMAND_LONG", "airspeed_m_s", airspeed_m_s, 0.0, MAX_SPEED_M_S)
        third = slew_m_s2 if self.speed_command == MAV_CMD_GUIDED_CHANGE_SPEED else -1.0
        return encode_command_long(target_system, target_component, self.speed_command,
                                   (0.0, v, third))

    def change_altitude(self, target_system: int, target_component: int, height_m: float):
        """MAV_CMD_GUIDED_CHANGE_ALTITUDE: ``height_m`` above home, the autopilot's climb rate."""
        return encode_change_altitude(target_system, target_component, height_m)


ARDUPILOT = AutopilotProfile(
    "ardupilot", MAV_AUTOPILOT_ARDUPILOTMEGA, TYPE_MASK_ARDUPLANE,
    mode_base=MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode_custom=ARDUPLANE_MODE_GUIDED, mode_sub=0,
    heartbeat_mode=ARDUPLANE_MODE_GUIDED, heartbeat_mode_mask=0xFFFFFFFF,
    speed_height="autopilot", speed_command=MAV_CMD_GUIDED_CHANGE_SPEED, altitude_command=True,
    prestream_s=0.0, stream_outside_mode=False,
    own_modes=(("rtl", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, enums.ARDUPLANE_MODE_RTL, 0)),
               ("loiter", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, enums.ARDUPLANE_MODE_LOITER, 0))))
PX4 = AutopilotProfile(
    "px4", MAV_AUTOPILOT_PX4, TYPE_MASK_PX4,
    mode_base=MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode_custom=PX4_MAIN_MODE_OFFBOARD, mode_sub=0,
    heartbeat_mode=PX4_MAIN_MODE_OFFBOARD << 16, heartbeat_mode_mask=0xFF << 16,  # main mode
    speed_height="daemon", speed_command=None, altitude_command=False,
    prestream_s=1.0, stream_outside_mode=True,
    own_modes=(("rtl", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, enums.PX4_MAIN_MODE_AUTO,
                        enums.PX4_AUTO_RTL)),
               ("loiter", (MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, enums.PX4_MAIN_MODE_AUTO,
                           enums.PX4_AUTO_LOITER))))
PROFILES = {p.name: p for p in (ARDUPILOT, PX4)}
CONTROL_MODE_NAME = {"ardupilot": "GUIDED", "px4": "OFFBOARD"}
OWN_MODE_NAME = {("ardupilot", "rtl"): "RTL", ("ardupilot", "loiter"): "LOITER",
                 ("px4", "rtl"): "Return", ("px4", "loiter"): "Hold"}

# What the daemon asks every vehicle for: streams (Hz, MAV_CMD_SET_MESSAGE_INTERVAL) and
# messages once (MAV_CMD_REQUEST_MESSAGE)
TELEMETRY_RATES_HZ = {"ATTITUDE": 20.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 10.0,
                      "VFR_HUD": 4.0, "SYS_STATUS": 1.0, "BATTERY_STATUS": 2.0,
                      "SYSTEM_TIME": 1.0, "WIND": 1.0}
ONE_SHOT = ("GPS_GLOBAL_ORIGIN", "HOME_POSITION")


def telemetry_requests(target_system: int, target_component: int) -> list:
    """The commands that ask a vehicle for ``TELEMETRY_RATES_HZ`` and the ``ONE_SHOT``
    messages."""
    ids = (target_system, target_component)
    return ([encode_set_message_interval(*ids, MSG_ID[name], hz)
             for name, hz in TELEMETRY_RATES_HZ.items()]
            + [encode_request_message(*ids, MSG_ID[name]) for name in ONE_SHOT])
