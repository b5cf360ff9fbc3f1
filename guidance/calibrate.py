"""``guidance calibrate --mavlink URL --tlog FILE``: a flight that sweeps airspeed and bank for
``guidance fit-power``.

``Sweep`` is the plan, pure: each airspeed of ``speeds_m_s`` in turn, and at each the banks of
``banks_deg`` in turn (alternating left and right), every cell held for ``hold_s`` vehicle
seconds, the first at each airspeed ``settle_s`` longer (an autopilot's airspeed loop answers
a step in about 5 s); the steadiness rule of ``guidance.power_fit`` keeps only what is steady.

``CalibrationFlight`` flies it the daemon's way (``guidance.daemon``): vehicle time from the
autopilot's stamps (``guidance.vehicle_time``), the mode asked for and never fought
(``guidance.handover``), SET_ATTITUDE_TARGET at 10 Hz of vehicle time with the cell's bank and
MAV_CMD_GUIDED_CHANGE_SPEED / _CHANGE_ALTITUDE when due (``guidance.command_schedule``;
ArduPlane's TECS, or the bundled sim-vehicle, holds the airspeed and the height: the ArduPilot
profile of ``bridge.profiles``), HEARTBEAT at 1 Hz and the telemetry rates the daemon asks for
(BATTERY_STATUS at 2 Hz, VFR_HUD at 4 Hz, ATTITUDE at 20 Hz). The sweep's clock starts when
the vehicle is first in GUIDED; while it is out of it (a pilot took over) the flight sends
nothing and the cells run on. The link's tlog is the log to fit. When the sweep is over the
flight stops sending: the vehicle's own timeout takes over (ArduPlane and the sim: 3 s
without an attitude target, then they loiter).
"""

from __future__ import annotations

import logging
import math
import signal
import sys
import time
from dataclasses import dataclass

from bridge import codec, fields, profiles
from guidance import argtypes
from guidance.argtypes import EXIT_BAD_INPUT
from guidance.command_schedule import CommandSchedule
from guidance.config import Config, ConfigError
from guidance.handover import Handover
from guidance.vehicle_time import VehicleTime

log = logging.getLogger("guidance")

STAMPED = ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SYSTEM_TIME")
HOLD_S = 20.0                  # vehicle seconds per cell
SETTLE_S = 10.0                # ... and this more for the first at each airspeed
COMMAND_PERIOD_S = 0.1         # SET_ATTITUDE_TARGET at 10 Hz of vehicle time
HEARTBEAT_PERIOD_S = 1.0
MAX_BATCH = 64                 # messages taken between two services, as the daemon's
STALE_AFTER_S = 1.5            # wall seconds of silence: stop sending until telemetry returns


@dataclass(frozen=True)
class Sweep:
    """The cells of a calibration flight (see the module), in vehicle seconds from its start:
    the first cell at each airspeed is held ``settle_s`` longer, for the airspeed to settle."""

    speeds_m_s: tuple[float, ...]
    banks_deg: tuple[float, ...]
    hold_s: float = HOLD_S
    settle_s: float = SETTLE_S

    @classmethod
    def for_config(cls, cfg: Config, speeds=None, banks=None, hold_s: float = HOLD_S,
                   settle_s: float = SETTLE_S) -> Sweep:
        """Default: the airspeeds from the envelope's least to its most in about 2.5 m/s
        steps, and wings level, half and full bank; checked against the envelope."""
        u = cfg.uav
        if speeds is None:
            n = max(2, math.ceil((u.max_speed_m_s - u.min_speed_m_s) / 2.5) + 1)
            speeds = tuple(u.min_speed_m_s + i * (u.max_speed_m_s - u.min_speed_m_s) / (n - 1)
                           for i in range(n))
        if banks is None:
            banks = (0.0, u.max_bank_deg / 2, u.max_bank_deg)
        bad = [v for v in speeds if not u.min_speed_m_s <= v <= u.max_speed_m_s]
        if bad:
            raise ConfigError(f"--speeds: must be within uav.min_speed_m_s to "
                              f"uav.max_speed_m_s ({u.min_speed_m_s:g} to "
                              f"{u.max_speed_m_s:g}), got {bad[0]:g}")
        bad = [b for b in banks if not 0 <= b <= u.max_bank_deg]
        if bad:
            raise ConfigError(f"--banks: must be within 0 to uav.max_bank_deg "
                              f"({u.max_bank_deg:g}), got {bad[0]:g}")
        return cls(tuple(speeds), tuple(banks), hold_s, settle_s)

    @property
    def cells(self) -> list[tuple[float, float, float]]:
        """(airspeed_m_s, bank_rad, seconds) of each cell in flying order, the banks
        alternating side."""
        out = []
        for v in self.speeds_m_s:
            for i, b in enumerate(self.banks_deg):
                side = -1.0 if len(out) % 2 else 1.0
                out.append((v, side * math.radians(b), self.hold_s + (self.settle_s if i == 0
                                                                      else 0.0)))
        return out

    @property
    def duration_s(self) -> float:
        return sum(c[2] for c in self.cells)

    def at(self, t_s: float) -> tuple[int, float, float] | None:
        """(cell index, airspeed_m_s, bank_rad) at ``t_s`` from the start; None once over."""
        end = 0.0
        for k, (v, bank, held) in enumerate(self.cells):
            end += held
            if t_s < end:
                return k, v, bank
        return None


class CalibrationFlight:
    """The loop of a calibration flight on one link (see the module)."""

    def __init__(self, link, sweep: Sweep, altitude_m: float, *, target_system: int = 1,
                 target_component: int = 1, slew_m_s2: float = 2.0, wall_clock=time.monotonic,
                 set_mode: bool = True):
        self.link = link
        self.sweep = sweep
        self.altitude_m = altitude_m
        self.ids = (target_system, target_component)
        self.slew_m_s2 = slew_m_s2
        self.wall = wall_clock
        self.profile = profiles.ARDUPILOT
        self.time = VehicleTime(STALE_AFTER_S)
        self.handover = Handover.for_profile(self.profile, set_mode=set_mode)
        self.schedule = CommandSchedule(COMMAND_PERIOD_S)
        self.start_s: float | None = None          # vehicle time the sweep started
        self.cell: int | None = None
        self.done = False
        self.events: list = []                     # (vehicle s, what)
        self.commands_sent = 0
        self._vehicle_hb = False
        self._rates_asked = False
        self._next_hb_v: float | None = None
        self._next_hb_wall = 0.0
        self._stream_since_s: float | None = None

    def run(self) -> None:
        while not self.done:
            self.step(self.wall() + 0.05)

    def stop(self) -> None:
        self.done = True

    def step(self, deadline_s: float) -> None:
        """Take what has come (at most ``MAX_BATCH`` messages: a fast vehicle never stops
        sending), then send what is due."""
        msg = self.link.recv(deadline_s)
        for _ in range(MAX_BATCH):
            if msg is None:
                break
            self._handle(msg)
            msg = self.link.recv(self.wall())
        if msg is not None:
            self._handle(msg)
        self._service()

    # ---- receiving ----------------------------------------------------------------------
    def _handle(self, msg) -> None:
        if msg.get_srcComponent() != self.ids[1]:
            return
        try:
            value = codec.decode(msg)
        except fields.FieldError:
            return
        mtype = msg.get_type()
        if mtype in STAMPED:
            try:
                self.time.stamp(value.time_boot_s, self.wall())
            except fields.FieldError:
                return
        elif mtype == "HEARTBEAT" and value.is_vehicle:
            self._vehicle_hb = True
            line = self.handover.on_heartbeat(self.time.now_s or 0.0,
                                              self.profile.in_control_mode(value))
            if line is not None:
                log.info(line)
                self.events.append((self.time.now_s, self.handover.state))
                self.schedule.forget()               # GUIDED forgets speed and height
        elif mtype == "COMMAND_ACK" and value.command == codec.MAV_CMD_DO_SET_MODE:
            self.handover.on_ack(value.result == codec.MAV_RESULT_ACCEPTED)

    # ---- sending ------------------------------------------------------------------------
    def _service(self) -> None:
        now, wall = self.time.now_s, self.wall()
        self.time.silence.went_silent(wall)
        fresh = now is not None and self.time.silence.fresh
        self._heartbeat(now if fresh else None, wall)
        if not fresh or not self._vehicle_hb or self.done:
            return
        if not self._rates_asked:
            self._rates_asked = True
            for m in profiles.telemetry_requests(*self.ids):
                self.link.send(m)
        if self.schedule.next_s is None:
            self.schedule.start(now)
        streamed = 0.0 if self._stream_since_s is None else now - self._stream_since_s
        if self.handover.ask_now(now, streamed):
            self.link.send(self.profile.set_mode(*self.ids))
        if self.handover.commanding and self.start_s is None:
            self.start_s = now
            log.info("t=%.2f s: sweep of %d cells, %g s each (%g s)", now,
                     len(self.sweep.cells), self.sweep.hold_s, self.sweep.duration_s)
        tau = self.schedule.tick_due(now, math.inf)
        if tau is not None:
            self.schedule.ticked(tau)
            self._command(tau)

    def _command(self, tau: float) -> None:
        elapsed = 0.0 if self.start_s is None else tau - self.start_s
        at = self.sweep.at(elapsed)
        if at is None:
            self.done = True
            log.info("t=%.2f s: sweep done; no more attitude targets", tau)
            self.events.append((tau, "done"))
            return
        k, speed, bank = at
        if k != self.cell and self.start_s is not None:
            self.cell = k
            log.info("t=%.2f s: cell %d of %d: airspeed %g m/s, bank %+.0f deg", tau, k + 1,
                     len(self.sweep.cells), speed, math.degrees(bank))
        if not self.handover.streaming:
            return
        if self.start_s is None:
            bank = 0.0                               # before GUIDED: wings level asked for
        if self.link.send(codec.encode_attitude_target(
                max(tau - self.time.boot_zero_s, 0.0), bank, 0.0, target_system=self.ids[0],
                target_component=self.ids[1], type_mask=self.profile.type_mask)):
            self.commands_sent += 1
            if self._stream_since_s is None:
                self._stream_since_s = tau
        if not self.handover.commanding:
            return
        if self.schedule.speed_due(tau, speed):
            self.link.send(self.profile.change_speed(*self.ids, speed, self.slew_m_s2))
        if self.schedule.height_due(tau):
            self.link.send(self.profile.change_altitude(*self.ids, self.altitude_m))

    def _heartbeat(self, now: float | None, wall: float) -> None:
        due = (now is not None and (self._next_hb_v is None or now >= self._next_hb_v)) or \
            (now is None and wall >= self._next_hb_wall)
        if not due:
            return
        self.link.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                              codec.MAV_AUTOPILOT_INVALID, 0, 0))
        self._next_hb_wall = wall + HEARTBEAT_PERIOD_S
        if now is not None:
            self._next_hb_v = now + HEARTBEAT_PERIOD_S


# --------------------------------------------------------------------------- the command

def add_arguments(p) -> None:
    p.add_argument("--mavlink", dest="url", required=True, type=argtypes.mavlink_url,
                   metavar="URL",
                   help="the vehicle: a pymavlink connection string (udp:127.0.0.1:14550 "
                        "listens there, as the daemon does)")
    argtypes.add_config(p, "uav: the envelope swept; scenario.altitude_m: the height held")
    p.add_argument("--tlog", dest="log_out", required=True, type=argtypes.output_file,
                   metavar="FILE", help="the flight's log, for guidance fit-power")
    p.add_argument("--speeds", type=argtypes.number_list, metavar="V,V,...",
                   help="airspeeds to hold, m/s (default: the envelope in ~2.5 m/s steps)")
    p.add_argument("--banks", type=argtypes.number_list, metavar="DEG,DEG,...",
                   help="banks to hold at each airspeed, deg (default: 0, half and full "
                        "uav.max_bank_deg)")
    p.add_argument("--hold", type=argtypes.positive_number, default=HOLD_S, metavar="S",
                   help=f"vehicle seconds per cell (default {HOLD_S:g})")
    p.add_argument("--settle", type=argtypes.nonnegative_number, default=SETTLE_S,
                   metavar="S", help=f"vehicle seconds more for the first cell at each "
                                     f"airspeed (default {SETTLE_S:g})")
    p.add_argument("--target-system", type=argtypes.system_id, default=1, metavar="N",
                   help="the vehicle's system id (default 1)")
    p.add_argument("--quiet", action="store_true", help="log warnings only")


def cmd(args) -> int:
    """Fly the sweep; exit 0 when it is done (130 on Ctrl-C: the tlog holds what was flown)."""
    argtypes.log_to_stderr(args.quiet)
    # after the prologue: bridge.link imports pymavlink, whose dialect follows MAVLINK20
    from bridge.link import Link, LinkError

    try:
        cfg = argtypes.configuration(args)
        sweep = Sweep.for_config(cfg, args.speeds, args.banks, args.hold, args.settle)
        link = Link(args.url, source_system=args.target_system,
                    source_component=codec.MAV_COMP_ID_ONBOARD_COMPUTER,
                    target_system=args.target_system, tlog=args.log_out, reply_to="vehicle")
    except (ConfigError, LinkError) as e:
        print(f"guidance calibrate: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    flight = CalibrationFlight(link, sweep, cfg.scenario.altitude_m,
                               target_system=args.target_system,
                               slew_m_s2=cfg.uav.max_accel_m_s2)
    signal.signal(signal.SIGTERM, lambda signum, frame: flight.stop())
    log.info("calibration sweep: airspeeds %s m/s, banks %s deg, %g s each: %g s of flight; "
             "listening on %s", ",".join(f"{v:g}" for v in sweep.speeds_m_s),
             ",".join(f"{b:g}" for b in sweep.banks_deg), sweep.hold_s, sweep.duration_s,
             args.url)
    try:
        flight.run()
    except KeyboardInterrupt:
        return 130
    finally:
        link.close()
    return 0
