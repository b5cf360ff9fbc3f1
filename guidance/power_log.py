"""Flight logs as ``guidance fit-power`` reads them: a tlog's roll, airspeed and battery on the
vehicle's own clock.

``read_flight_logs(paths)`` reads each .tlog (``bridge.link.read_tlog``: pymavlink's reader
with the project's dialect) and keeps, from the vehicle's autopilot (component 1,
MAV_COMP_ID_AUTOPILOT1; a daemon's tlog also holds what the daemon sent, and a camera's
messages), ATTITUDE (roll), VFR_HUD (airspeed, climb) and BATTERY_STATUS (pack voltage,
current, energy and charge consumed), decoded by ``bridge.codec`` (a message with a bad field
is dropped and counted).

Time is the vehicle's: ATTITUDE and SYSTEM_TIME carry ``time_boot_ms``; VFR_HUD and
BATTERY_STATUS carry no stamp and are placed at the newest stamp before them (ATTITUDE comes
at 20 Hz, so within 50 ms). The tlog's own record times are wall times and are not used: a sim
at ``--speedup 20`` flies 20 vehicle seconds per wall second. A stamp more than ``MAX_BACK_S``
behind the newest (a reboot) or a gap of more than ``MAX_GAP_S`` starts a new *flight*: every
row carries its flight's number, and no steady window (``guidance.power_fit``) spans two. The
logs of several files are numbered on from each other. Two vehicles (system ids) in one log
are refused.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from bridge import codec, fields
from bridge.link import read_tlog

AUTOPILOT_COMPONENT = codec.MAV_COMP_ID_AUTOPILOT1
TYPES = ("ATTITUDE", "SYSTEM_TIME", "VFR_HUD", "BATTERY_STATUS")
STAMPED = ("ATTITUDE", "SYSTEM_TIME")
MAX_GAP_S = 5.0                      # vehicle seconds between stamps within one flight
MAX_BACK_S = 1.0                     # a stamp this far behind the newest is a late one


class FlightLogError(ValueError):
    """A log that cannot be used: unreadable, or holding more than one vehicle."""


@dataclass
class FlightLog:
    """The rows of one or more logs, each row ``[flight, t_s, ...]`` in vehicle seconds:

    attitude (n, 3): flight, t_s, roll_rad;
    hud (n, 4): flight, t_s, airspeed_m_s, climb_m_s;
    battery (n, 6): flight, t_s, voltage_v, current_a, energy_wh, consumed_mah (NaN: not sent).
    """

    attitude: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    hud: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    battery: np.ndarray = field(default_factory=lambda: np.zeros((0, 6)))
    flights: int = 0
    dropped: int = 0                 # messages with a bad field
    files: list = field(default_factory=list)


def _nan(x: float | None) -> float:
    return np.nan if x is None else float(x)


def read_flight_logs(paths: Iterable[str]) -> FlightLog:
    """The rows of every log in ``paths`` (see the module)."""
    rows: dict[str, list] = {"attitude": [], "hud": [], "battery": []}
    out = FlightLog()
    for path in paths:
        try:
            _read_one(str(path), rows, out)
        except OSError as e:                          # LinkError: not a file, not a log
            raise FlightLogError(str(e)) from None
        out.files.append(str(path))
    widths = {"attitude": 3, "hud": 4, "battery": 6}
    for key, width in widths.items():
        setattr(out, key, np.array(rows[key], dtype=float).reshape(-1, width))
    return out


def _read_one(path: str, rows: dict[str, list], out: FlightLog) -> None:
    system = None
    t_s: float | None = None                       # the newest stamp of this flight
    flight = out.flights - 1                       # none yet in this file
    for _, msg in read_tlog(path, TYPES):
        if msg.get_srcComponent() != AUTOPILOT_COMPONENT:
            continue
        if system is None:
            system = msg.get_srcSystem()
        elif msg.get_srcSystem() != system:
            raise FlightLogError(f"{path}: two vehicles in one log (systems {system} and "
                                 f"{msg.get_srcSystem()}); fit one at a time")
        mtype = msg.get_type()
        try:
            value = codec.decode(msg)
        except fields.FieldError:
            out.dropped += 1
            continue
        if mtype in STAMPED:
            stamp = value.time_boot_s
            if t_s is None or not -MAX_BACK_S <= stamp - t_s <= MAX_GAP_S:
                flight += 1                           # the first, a reboot or a gap
                t_s = stamp
            t_s = max(t_s, stamp)                     # one late stamp does not move it back
            if mtype == "ATTITUDE":
                rows["attitude"].append((flight, t_s, value.roll_rad))
        elif t_s is None:
            continue                                  # no clock yet
        elif mtype == "VFR_HUD":
            rows["hud"].append((flight, t_s, value.airspeed_m_s, value.climb_m_s))
        else:
            rows["battery"].append((flight, t_s, _nan(value.voltage_v), _nan(value.current_a),
                                    _nan(value.energy_consumed_wh), _nan(value.consumed_mah)))
    out.flights = flight + 1
