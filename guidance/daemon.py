"""The guidance daemon, ``guidance --mavlink URL``: one loop on vehicle time (the command
line is ``guidance.daemon_cli``; this module is the I/O shell around pure pieces).

The loop (``Daemon.run``): receive with a deadline (``Link.recv``), decode (``bridge.codec``;
a NaN or out-of-range field drops the message and is counted), feed every stamp to the
``VehicleClock``, and step the ``GuidanceController`` (tracker and planner):

- each camera frame (DETECTION_FRAME + its DETECTIONs, assembled; on the vehicle's link or on
  ``camera_link``, since ArduPlane forwards no dialect message) steps the tracker; the mission
  starts on the camera's frame grid (``guidance.mission_start``);
- every ``planner.replan_period_s`` (4 s) of vehicle time, once that instant's frame is in (or
  ``frame_wait_s`` has passed), a plan from the vehicle's state at that instant
  (``guidance.vehicle_state``: its own frame, measured airspeed and height above home; a
  sample older than the instant predicted to it; wind: ``guidance.wind_estimate``) and the
  tracks predicted to it; ``guidance.plan_ledger`` records it and how late it was. The plan
  is made on a thread of its own (``DaemonSettings.plan_in_thread``; the compiled kernels let
  go of the interpreter's lock) while the loop goes on receiving and streaming the last plan's
  setpoints (up to the instant after the next one's: ``_stream_until_s``): a slow plan makes a
  late plan, not a gap in the setpoint stream that an autopilot's offboard timeout would take
  for a lost companion. One plan at a time; one begun before a reboot, or one whose next
  instant passed unplanned (a telemetry silence), is dropped; one answering an instant before
  the position was lost is kept for the warm start but not flown;
- the freshness rule (``guidance.freshness``, limits ``daemon.*_max_age_s``): with no fresh
  position no plans and no commands, until the first plan made once one is fresh again;
- SET_ATTITUDE_TARGET at 10 Hz of vehicle time on the plan's grid, and the speed and height
  commands when due (``guidance.command_schedule``); who holds speed and height is the
  profile's (``bridge.profiles``): ArduPlane's TECS, or on PX4 the daemon's own loops
  (``guidance.speed_height``). No open-loop throttle ever goes to an autopilot. It commands
  only while the heartbeat shows the control mode (``guidance.handover``: asks with backoff,
  never fights a pilot who leaves it);
- HEARTBEAT at 1 Hz (vehicle time while telemetry flows, else wall time), component 191;
- the ground station's side (``guidance.daemon_operator``): the tracks on its map, its ROI
  commands, and the lost-target rule.

Vehicle time only (``guidance.vehicle_time``): the stamps of the vehicle's autopilot
(``settings.target_component``; other components' messages, camera ones aside, are ignored and
counted) move the clock, each through its plausibility gate (``bridge.clock``: a jump is held
until a second stamp confirms it; a confirmed jump back is a reboot: the schedule starts over,
the tracker from its own belief). Camera frames are placed on it and never move it, each
checked against the vehicle's pose at its time (``guidance.frame_intake``). Two wall-clock
rules: telemetry silent for ``stale_after_s`` (1.5 s) stops the commands until it returns,
and a plan is late when its first setpoint reached the vehicle more than
``daemon.plan_deadline_s`` (0.5 s; ``--plan-deadline``) of vehicle time after its instant,
link delay included (TIMESYNC, sent with each heartbeat; ``VehicleTime.command_anchor``).
"""

from __future__ import annotations

import gc
import json
import logging
import math
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bridge import codec, fields, profiles
from guidance import daemon_record
from guidance.command_schedule import CommandSchedule
from guidance.controller import GuidanceController, PlanJob
from guidance.daemon_operator import Desk
from guidance.daemon_settings import DaemonCounters, DaemonSettings
from guidance.frame_intake import FrameGate, FrameIntake, pose_at
from guidance.freshness import MaxAges
from guidance.handover import Handover
from guidance.mission_start import MissionStart
from guidance.models.kinematics import uav_step
from guidance.plan_ledger import PlanLedger, plan_row
from guidance.speed_height import SpeedHeightController
from guidance.turn_fit import PlanTurn
from guidance.vehicle_state import FEEDS, VehicleState
from guidance.vehicle_time import VehicleTime

log = logging.getLogger("guidance")

STAMPED = ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SYSTEM_TIME")
CAMERA = ("DETECTION_FRAME", "DETECTION")
MAX_BATCH = 64               # messages handled between two services of the schedule
PLAN_POLL_S = 0.002          # wall seconds the loop waits for a message while a plan is made
MIN_PLAN_HEIGHT_M = 10.0     # a measured height below this is not a camera height
FLIGHT_EVERY_S = 0.5         # vehicle seconds between the record's flight samples


class PlanUnderWay(NamedTuple):
    """A plan on the planning thread: what ``Daemon._install`` needs once it is made."""

    future: Future               # of ``made(job)``
    job: PlanJob
    uav: np.ndarray
    turn_factor: float
    wait_ms: float | None        # from the newest telemetry stamp to the plan's start
    epoch: int                   # the mission it was begun in


def made(job: PlanJob, wall_clock) -> tuple:
    """(the job's plan, the planner's time in ms on ``wall_clock``): on the loop or on the
    planning thread."""
    t0 = wall_clock()
    result = job.run()
    return result, (wall_clock() - t0) * 1e3


class Daemon:
    """The loop around one link, one controller and one vehicle."""

    def __init__(self, link, cfg, prior, settings: DaemonSettings | None = None,
                 wall_clock=time.monotonic, camera_link=None, hold: bool = False):
        self.link = link
        self.camera_link = camera_link
        self.cfg = cfg
        self.settings = st = settings or DaemonSettings()
        self.profile = p = profiles.PROFILES[st.profile]
        self.wall = wall_clock
        self.time = VehicleTime(st.stale_after_s)
        self.clock, self.silence = self.time.clock, self.time.silence
        self.ctl = GuidanceController(cfg, prior)
        self.handover = Handover.for_profile(p, set_mode=st.set_mode)
        self.speed_height = SpeedHeightController() if p.speed_height == "daemon" else None
        self.turn = PlanTurn(cfg.daemon.turn_rate_factor, cfg.planner.step_s)  # measured k
        o = cfg.origin
        self.vehicle = VehicleState(fields.GeoOrigin(o.lat_deg, o.lon_deg, o.alt_amsl_m),
                                    MaxAges.from_config(cfg.daemon), cfg.daemon.wind_triangle)
        self._position_lost = False
        self._commands_from_s = -math.inf     # no setpoints from a plan this old or older
        self.frames = FrameIntake(FrameGate.for_camera(cfg.camera))
        self.counters = DaemonCounters()
        self.schedule = CommandSchedule(1.0 / st.command_rate_hz,
                                        bank_slew_deg_s=st.bank_slew_deg_s, refresh_s=st.refresh_s)
        self._stream_since_s: float | None = None
        self._next_hb_v: float | None = None
        self._next_hb_wall = 0.0
        self._vehicle_hb = None
        self._rates_asked = False
        self._next_status_s: float | None = None
        self._next_flight_s = 0.0
        self._stop = False
        self.hold = hold                  # no mission until ``release`` (the cue is coming)
        self.start_rule = MissionStart(lambda: self.camera_link is not None,
                                       cfg.camera.frame_period_s)
        self.samples: list = []
        self.ledger = PlanLedger(cfg.daemon.plan_deadline_s)
        self.flight: list = []            # measured vs commanded, every FLIGHT_EVERY_S
        self.events: list = []
        self.desk = Desk(self)            # the ground station's side: map, ROI, lost rule
        self._planning = ThreadPoolExecutor(1, thread_name_prefix="planner") \
            if st.plan_in_thread else None
        self._in_flight: PlanUnderWay | None = None
        self._epoch = 0                   # missions begun: a plan of an earlier one is dropped

    @property
    def plans(self) -> list[dict]:
        return self.ledger.plans

    # ---- the loop -----------------------------------------------------------------------
    def stop(self) -> None:
        self._stop = True

    def close(self) -> None:
        """Let the planning thread go (a plan under way is finished and dropped)."""
        if self._planning is not None:
            self._planning.shutdown(wait=False, cancel_futures=True)

    def release(self, prior) -> None:
        """The cue came: the mission starts from it at the next position."""
        self.ctl.set_prior(prior)
        self.hold = False

    def warm_up(self) -> None:
        """Throw-away tracker steps and plans, so the first real ones are not slowed; what
        exists then (modules, compiled code) is left out of garbage collection (short pauses)."""
        self.ctl.warm_up(np.array([0.0, 0.0, self.cfg.uav.initial_speed_m_s, 0.0]))
        gc.collect()
        gc.freeze()

    def run(self, until=None) -> None:
        """Loop until ``stop()`` (or ``until()`` returns True)."""
        while not self._stop and not (until is not None and until()):
            making = self._in_flight is not None and not self._in_flight.future.done()
            self.step(self.wall() + (PLAN_POLL_S if making else 0.05))

    def step(self, deadline_s: float) -> None:
        if self.camera_link is not None:
            while (msg := self.camera_link.recv(self.wall())) is not None:
                self._handle(msg, from_camera=True)
        msg = self.link.recv(deadline_s)
        for _ in range(MAX_BATCH):      # what is already here, until something falls due
            if msg is None:
                break
            self._handle(msg)
            if self._due():
                break
            msg = self.link.recv(self.wall())
        else:
            if msg is not None:
                self._handle(msg)
        self._service()

    def _due(self) -> bool:
        """Vehicle time has reached a plan, sample or command instant: serve it now."""
        now = self.clock.now_s
        if now is None or not self.ctl.started:
            return False
        tick = self.schedule.next_s
        nxt = min(self.ctl.next_plan_s, self.ctl.next_sample_s,
                  math.inf if tick is None else tick)
        return now >= nxt - 1e-9

    # ---- receiving ----------------------------------------------------------------------
    def _handle(self, msg, from_camera: bool = False) -> None:
        mtype = msg.get_type()
        if mtype in ("COMMAND_LONG", "COMMAND_INT") and not from_camera and \
                self.desk.on_command(msg):
            return                                      # addressed to us: a ground station's
        if mtype not in CAMERA and (from_camera or not self._from_vehicle(msg)):
            return                 # the camera link: frames only; the rest: the autopilot's
        try:
            value = codec.decode(msg)
        except fields.FieldError as e:
            d = self.counters.rejected_fields
            d[mtype] = n = d.get(mtype, 0) + 1
            if n <= 3 or n % 100 == 0:
                log.info("rejected %s (%d so far): %s", mtype, n, e)
            return
        if value is None:
            return
        if mtype in STAMPED and not self._stamp(value.time_boot_s):
            return
        if mtype == "DETECTION_FRAME" and not self.ctl.started and not (
                self.start_rule.camera_apart and self.clock.now_s is not None):
            return        # on the timeline once started, or to start on (a camera of its own)
        v = self.vehicle
        if mtype == "HEARTBEAT":
            self._on_vehicle_heartbeat(value)
        elif mtype in FEEDS:                  # unstamped ones at the newest time
            v.feed(mtype, value, self.time.timeline(value.time_boot_s) if mtype in STAMPED
                   else self.clock.now_s)
        elif mtype == "COMMAND_ACK":
            self.counters.ack(value.command, value.result)
            accepted = value.result == codec.MAV_RESULT_ACCEPTED
            if value.command == codec.MAV_CMD_DO_SET_MODE:
                self.handover.on_ack(accepted)
            if not accepted:
                log.info("command %d refused by the vehicle (result %d)", value.command,
                         value.result)
        elif mtype == "DETECTION_FRAME":
            self._on_frame_part(value, self.time.timeline(value.time_boot_s))
        elif mtype == "DETECTION":
            self._on_frame_part(value)
        elif mtype == "TIMESYNC" and value.tc1_s is not None:     # an answer to ours
            self.time.synced(value.tc1_s, value.ts1_s, self.wall())
        if not self.ctl.started and not self.hold and v.latest is not None and \
                (start := self.start_rule.on_position(v.latest.t_s)) is not None:
            self._start_mission(*start)
        self._say_notes()

    def _say_notes(self) -> None:
        for note in self.vehicle.notes:
            (log.warning if note.warning else log.info)(note)
        self.vehicle.notes.clear()

    def _from_vehicle(self, msg) -> bool:
        """From the vehicle's autopilot; other components' (but heartbeats) are counted."""
        comp = msg.get_srcComponent()
        if comp == self.settings.target_component or msg.get_type() == "HEARTBEAT":
            return comp == self.settings.target_component
        d = self.counters.other_component
        d[comp] = d.get(comp, 0) + 1
        if d[comp] == 1:
            log.info("%s from component %d of the vehicle's system ignored (and counted): its "
                     "state and clock are its autopilot's, component %d", msg.get_type(), comp,
                     self.settings.target_component)
        return False

    def _stamp(self, boot_s: float) -> bool:
        """Feed a stamp to the vehicle time; False if unusable or held. Start and reboots."""
        try:
            st = self.time.stamp(boot_s, self.wall())
        except fields.FieldError as e:
            d = self.counters.rejected_fields
            d["clock"] = d.get("clock", 0) + 1
            log.info("rejected a time stamp: %s", e)
            return False
        if st is None:
            if (n := self.clock.held) <= 3 or n % 100 == 0:
                log.info("t=%.2f s: a jump of the vehicle's clock to %.2f s held until another "
                         "stamp confirms it (%d so far)", self.clock.now_s, boot_s, n)
            return False
        t = st.reading.t_s
        if st.silence_ended_s is not None:
            log.info("t=%.2f s: telemetry back after %.1f s: commanding again", t,
                     st.silence_ended_s)
            self._event(t, "telemetry back")
        if st.reading.rebooted:
            self.counters.reboots += 1
            log.info("t=%.2f s: vehicle time went back to %.2f s: the vehicle rebooted; the "
                     "tracker goes on from its belief, %.1f s on", t, boot_s, st.away_s)
            self._event(t, "reboot")
            self.frames.reset()
            self.vehicle.clear()
            self._start_mission(t, away_s=st.away_s)
        elif st.first:
            self._next_hb_v = t
        return True

    def _start_mission(self, t_s: float, why: str = "", away_s: float | None = None) -> None:
        """(Re)start the tracker and the schedule at vehicle time ``t_s``: the first time as
        ``guidance.mission_start`` says (``why``); after a reboot from the tracker's belief."""
        if not self.ctl.started:
            log.info("t=%.2f s: %s; mission clock starts", t_s, why)
        if away_s is not None and self.ctl.started:
            self.ctl.resume(t_s, away_s)
        else:
            self.ctl.start(t_s, self.time.boot_zero_s)
        self.schedule.start(t_s)
        self.desk.on_start(t_s)
        self._next_hb_v = t_s
        self._next_status_s = t_s + self.settings.status_every_s
        self._stream_since_s = None
        self._epoch += 1

    def _event(self, t_s: float | None, what: str, **where) -> None:
        """A logged state change, with the UNIX time the tlog's records are stamped in."""
        self.events.append({"t_s": t_s, "unix_s": time.time(), "event": what, **where})

    def _on_vehicle_heartbeat(self, hb) -> None:
        first = self._vehicle_hb is None
        self._vehicle_hb = hb
        for level, line in daemon_record.first_heartbeat(hb, self.profile) if first else ():
            log.log(level, line)
        was = self.handover.commanding
        line = self.handover.on_heartbeat(self.clock.now_s or 0.0,
                                          self.profile.in_control_mode(hb))
        if line is not None:
            log.info(line)
            self._event(self.clock.now_s, self.handover.state)
        if self.handover.commanding and not was:
            self.schedule.forget()                     # GUIDED forgets them: say them again
            if self.speed_height is not None:
                self.speed_height.reset()

    def _on_frame_part(self, part, t_s: float | None = None) -> None:
        """A piece of a camera frame; a header comes with its time on the timeline."""
        frame = self.frames.add(part, t_s, None if t_s is None else pose_at(self.vehicle, t_s))
        for note in self.frames.notes:
            log.warning(note)
        self.frames.notes.clear()
        if frame is not None and not self.ctl.started and not self.hold and \
                (start := self.start_rule.on_frame(frame.t_s)) is not None:
            self._start_mission(*start)                            # plans on the frame grid
        if frame is None or not self.ctl.started:
            return
        self.counters.frames += 1
        if not self.vehicle.take_frame(frame.t_s, self.clock.now_s):
            return                                       # older than the camera limit
        if not self.ctl.add_frame(frame):
            self.counters.frames_rejected += 1
            log.info("tracker rejected the frame at t=%.2f s: %s", frame.t_s,
                     self.ctl.tracker.stats.last_rejection)
        self.desk.after_frame(frame.t_s)

    # ---- the schedule -------------------------------------------------------------------
    def _service(self) -> None:
        wall = self.wall()
        if self.silence.went_silent(wall):
            self.counters.stale_events += 1
            log.info("t=%.2f s: no telemetry for %.1f s: stopped commanding",
                     self.clock.now_s, self.silence.after_s)
            self._event(self.clock.now_s, "telemetry lost")
        if self.silence.fresh and self.ctl.started:
            now = self.clock.now_s
            skipped = self.ctl.skip_to(now)
            if skipped:
                self.counters.skipped_plans += skipped
                log.info("t=%.2f s: %d plan instant(s) passed without telemetry; planning "
                         "for %.2f s", now, skipped, self.ctl.next_plan_s)
            self._sample(now)
            if self._position_fresh(now):
                self._collect_plan()
                self._maybe_plan(now)
                self._command(now)
            self._finish_latencies()
            self.desk.service(now)
            if now >= self._next_status_s:
                self._status(now)
        if self.silence.fresh:                 # streams asked for before the mission, too
            self._modes_and_rates(self.clock.now_s)
        self._heartbeat(wall)

    def _position_fresh(self, now: float) -> bool:
        """The freshness rule at ``now``; False while no position is fresh (no plans and no
        commands then, and commands again only from a plan made after it is back)."""
        self.vehicle.check(now)
        self._say_notes()
        lost = self.vehicle.position_lost
        if lost != self._position_lost:
            self._position_lost = lost
            self._event(now, "position stale" if lost else "position fresh")
            if lost:                             # plans until now were made before the loss
                self._commands_from_s = now
        return not lost

    def _frame_wait_over(self, t_s: float, now: float) -> bool:
        return not self.ctl.wait_for(t_s) or now >= t_s + self.settings.frame_wait_s

    def _sample(self, now: float) -> None:
        ctl = self.ctl
        while now >= ctl.next_sample_s - 1e-9 and self._frame_wait_over(ctl.next_sample_s, now):
            t = ctl.next_sample_s
            means, _ = ctl.sample(t)                    # and the next one a step later
            self.samples.append({"t_s": t, "boot_s": t - self.time.boot_zero_s,
                                 "means": means[:, :2].tolist()})

    def _maybe_plan(self, now: float) -> None:
        ctl = self.ctl
        t_p = ctl.next_plan_s
        if self._in_flight is not None or now < t_p - 1e-9 or \
                not self._frame_wait_over(t_p, now):
            return
        sample = self.vehicle.sample_at(t_p)
        if sample is None:
            return
        uav, wind = self.vehicle.plan_input(sample, t_p, self.cfg.planner.wind_aware)
        k = self.turn.factor_at(ctl.plan, t_p, sample.course_rad, self.handover.commanding)
        if t_p - sample.t_s > 1e-6:                      # predict the gap with the model
            accel, bank = ctl.control_at(sample.t_s) or (0.0, 0.0)
            u, w = self.cfg.uav, (0.0, 0.0) if wind is None else wind
            uav = np.array(uav_step(*uav, accel, bank, t_p - sample.t_s, u.min_speed_m_s,
                                    u.max_speed_m_s, w[0], w[1], k))
        if ctl.wait_for(t_p):
            self.counters.plans_without_frame += 1
        height = self.vehicle.height_m(t_p)
        last = self.time.rate.last
        wait_ms = None if last is None else (self.wall() - last[0]) * 1e3
        job = ctl.prepare_plan(t_p, uav, height_m=height if height is not None
                               and height >= MIN_PLAN_HEIGHT_M else None, turn_factor=k,
                               wind_ne_m_s=wind, loiter_ne_m=self.desk.loiter_ne_m)
        if self._planning is None:
            self._install(job, *made(job, self.wall), uav, k, wait_ms)
        else:
            self._in_flight = PlanUnderWay(self._planning.submit(made, job, self.wall), job,
                                           uav, k, wait_ms, self._epoch)

    def _collect_plan(self) -> None:
        """The plan of the planning thread, once it is made (its errors raised here). Dropped:
        one begun before the mission (re)started, and one whose next instant has passed
        unplanned (telemetry was silent meanwhile: the schedule skipped on)."""
        p = self._in_flight
        if p is None or not p.future.done():
            return
        self._in_flight = None
        result, ms = p.future.result()
        if p.epoch == self._epoch and \
                self.ctl.next_plan_s <= p.job.t_s + self.ctl.replan_s + 1e-9:
            self._install(p.job, result, ms, p.uav, p.turn_factor, p.wait_ms)

    def _install(self, job: PlanJob, result, ms: float, uav, k: float,
                 wait_ms: float | None) -> None:
        """The plan flown from now: its first setpoint at once (unless it answers an instant
        from before the position was lost), and its row in the ledger."""
        plan = self.ctl.install_plan(job, result)
        w1 = self.wall()
        if plan.t_s > self._commands_from_s:
            self._send_command(self.schedule.after_plan(job.t_s, self.time.now(w1)))
        self.ledger.add(plan_row(plan, uav, k, ms, wait_ms), None, w1)
        self._finish_latencies()

    def _finish_latencies(self, final: bool = False) -> None:
        for p in self.ledger.finish(**self.time.latency_basis(self.wall()), final=final):
            log.info("t=%.2f s: plan late by %.2f s of vehicle time (%.1f ms of wall time)",
                     p["t_s"], p["latency_s"] - self.ledger.deadline_s, p["ms"])

    def _command(self, now: float) -> None:
        if self.ctl.plan is None or self.ctl.plan.t_s <= self._commands_from_s:
            return
        tau = self.schedule.tick_due(now, self._stream_until_s())
        if tau is not None:
            self._send_command(tau)
            self.schedule.ticked(tau)

    def _stream_until_s(self) -> float:
        """The instant the plan flown streams up to: the next plan's (on the loop, that plan
        is made before the stream goes on), or on the planning thread the one after it (the
        plan streams on while its successor is made, waits for the frame of its instant or
        is dropped, but never in place of a later one: after a silence, none)."""
        if self._planning is None:
            return self.ctl.next_plan_s
        return self.ctl.plan.t_s + 2.0 * self.ctl.replan_s

    def _send_command(self, tau: float) -> None:
        """The setpoint for command tick ``tau``; speed and height commands when due."""
        st, ho, sched = self.settings, self.handover, self.schedule
        if not ho.streaming:
            return
        accel, plan_bank = self.ctl.control_at(tau)
        if st.bank_lead_s > 0:               # the autopilot's roll lags: lead it by as much
            plan_bank = self.ctl.control_at(tau + st.bank_lead_s)[1]
        bank = sched.bank(tau, plan_bank)    # a ramp with --bank-slew: a roll loop overshoots
        target = round(self.ctl.planned_speed_at(tau), 1)   # the airspeed this step ends at
        pitch, thrust = 0.0, 0.0                         # not read under type_mask 198
        if self.speed_height is not None:
            pitch, thrust = self.speed_height.step_on(self.vehicle, tau, sched.loop_dt(tau), bank,
                                                      target, self.cfg.scenario.altitude_m)
            if pitch is None:
                return                                   # no fresh airspeed and height
        msg = codec.encode_attitude_target(
            max(tau - self.time.boot_zero_s, 0.0), bank, thrust, target_system=st.target_system,
            target_component=st.target_component, type_mask=self.profile.type_mask,
            pitch_rad=pitch)
        if self.link.send(msg):
            self.counters.commands_sent += 1
            if self._stream_since_s is None:
                self._stream_since_s = tau
        sched.sent(tau, bank)
        if tau >= self._next_flight_s:
            self._next_flight_s = tau + FLIGHT_EVERY_S
            self.flight.append(self.vehicle.flight_row(
                tau, boot_s=tau - self.time.boot_zero_s, commanding=self.handover.commanding,
                bank_cmd_rad=bank, airspeed_cmd_m_s=target))
        if not ho.commanding:
            return
        p = self.profile
        if p.speed_command is not None and sched.speed_due(tau, target):
            self._send_long(p.change_speed(st.target_system, st.target_component, target,
                                           max(abs(accel), 0.1)))
        if p.altitude_command and sched.height_due(tau):
            self._send_long(p.change_altitude(st.target_system, st.target_component,
                                              self.cfg.scenario.altitude_m))

    def _send_long(self, msg) -> None:
        if self.link.send(msg):
            self.counters.other_commands_sent += 1

    def _modes_and_rates(self, now: float) -> None:
        st = self.settings
        if self._vehicle_hb is None:
            return
        if st.request_rates and not self._rates_asked:
            self._rates_asked = True
            for msg in profiles.telemetry_requests(st.target_system, st.target_component):
                self._send_long(msg)
        streamed = 0.0 if self._stream_since_s is None else now - self._stream_since_s
        if self.ctl.plan is not None and self.handover.ask_now(now, streamed):
            log.info("t=%.2f s: asking the vehicle for %s (request %d)", now,
                     self.handover.mode_name, self.handover.requests)
            self._send_long(self.profile.set_mode(st.target_system, st.target_component))

    def _heartbeat(self, wall: float) -> None:
        now = self.clock.now_s
        fresh = self.silence.fresh
        due = (fresh and self._next_hb_v is not None and now >= self._next_hb_v) or \
            (not fresh and wall >= self._next_hb_wall)
        if not due:
            return
        self.link.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                              codec.MAV_AUTOPILOT_INVALID, 0, 0))
        self.link.send(codec.encode_timesync(None, wall))      # the link's delay, answered
        self._next_hb_wall = wall + self.settings.heartbeat_period_s
        if fresh and now is not None:
            self._next_hb_v = now + self.settings.heartbeat_period_s

    def _status(self, now: float) -> None:
        self._next_status_s = now + self.settings.status_every_s
        log.info("%s", daemon_record.status_line(self, now))

    # ---- the record ---------------------------------------------------------------------
    def summary(self) -> dict:
        self._finish_latencies(final=True)
        return daemon_record.summary(self)

    def write_record(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(daemon_record.record(self)))
