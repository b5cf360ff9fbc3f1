"""The guidance daemon, ``guidance --mavlink URL``: one loop on vehicle time.

    guidance --mavlink URL [--config FILE] [--cue FILE] [--tlog FILE] [--signing-key FILE]
             [--autopilot ardupilot|px4] [--record FILE] [--plan-deadline S]

(the command line is ``guidance.daemon_cli``; this module is the loop).

The loop (``Daemon.run``): receive with a deadline (``Link.recv``), decode (``bridge.codec``;
a NaN or out-of-range field drops the message and is counted), feed every stamp to the
``VehicleClock``, and step the ``GuidanceController`` (tracker and planner, no I/O):

- each camera frame (DETECTION_FRAME + its DETECTIONs, assembled) steps the tracker;
- every ``planner.replan_period_s`` (4 s) of vehicle time, once that instant's frame is in (or
  ``frame_wait_s`` has passed), a plan from the UAV state of that instant (LOCAL_POSITION_NED,
  or GLOBAL_POSITION_INT about the configured origin without it: position, ground speed,
  course; a sample older than the instant is predicted to it with the model) and the tracks
  predicted to it;
- SET_ATTITUDE_TARGET streamed at 10 Hz of vehicle time: roll = the plan's bank for the current
  step, pitch = yaw = 0, the profile's type_mask, thrust from ``guidance.thrust``;
- HEARTBEAT at 1 Hz (vehicle time while telemetry flows, wall time otherwise) as an onboard
  controller (component 191).

Vehicle time only, except for two wall-clock rules: telemetry older than ``stale_after_s``
(1.5 s) of wall time stops the commands (logged) until it returns, and a plan's latency is
measured as the vehicle time elapsed from the instant it answers to its end, estimated from the
newest stamp and the vehicle-to-wall rate of the last seconds. A plan is late (a deadline miss)
when that latency exceeds ``plan_deadline_s`` (0.5 s of vehicle time, a quarter of the planning
step: the vehicle flew the previous plan's control that long). A stamp that goes back by more
than a second means the vehicle rebooted: the tracker restarts from the cue and the schedule
from that moment.

Profiles (``--autopilot``, ``bridge.profiles.PROFILES``): the mode asked for once at the start
(ArduPlane GUIDED at once; PX4 OFFBOARD after a second of setpoints, as PX4 requires), never
again if the pilot leaves it; the type_mask (134 ArduPlane, 7 PX4); and on ArduPlane a
MAV_CMD_GUIDED_CHANGE_SPEED to the speed the plan's step ends at whenever that changes.
SET_MESSAGE_INTERVAL asks for the SPEC's telemetry rates once.
"""

from __future__ import annotations

import gc
import json
import logging
import math
import time
from collections import deque
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger("guidance")

EXIT_BAD_INPUT = 2
TELEMETRY_RATES_HZ = {"ATTITUDE": 20.0, "GLOBAL_POSITION_INT": 10.0, "LOCAL_POSITION_NED": 10.0,
                      "VFR_HUD": 4.0, "SYS_STATUS": 1.0, "BATTERY_STATUS": 2.0,
                      "SYSTEM_TIME": 1.0}
STAMPED = ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "SYSTEM_TIME")
RATE_WINDOW_S = 2.0          # wall seconds of stamps behind the vehicle-to-wall rate
RATE_MIN_SPAN_S = 0.5        # ... and the least that makes it known
MODE_RETRY_S = 2.0           # vehicle seconds between mode requests
MODE_TRIES = 3
PX4_PRESTREAM_S = 1.0        # PX4 wants setpoints for 1 s before OFFBOARD
STATE_HISTORY = 32           # LOCAL_POSITION_NED samples kept (3 s at 10 Hz)


@dataclass(frozen=True)
class DaemonSettings:
    profile: str = "ardupilot"
    target_system: int = 1
    target_component: int = 1
    command_rate_hz: float = 10.0
    heartbeat_period_s: float = 1.0
    stale_after_s: float = 1.5            # wall
    plan_deadline_s: float = 0.5          # vehicle
    frame_wait_s: float = 0.2             # vehicle
    set_mode: bool = True
    request_rates: bool = True
    status_every_s: float = 50.0          # vehicle seconds between status lines


@dataclass
class DaemonCounters:
    commands_sent: int = 0                # SET_ATTITUDE_TARGET
    other_commands_sent: int = 0          # COMMAND_LONG
    acks: dict = field(default_factory=dict)          # "command:result" -> count
    rejected_fields: dict = field(default_factory=dict)
    frames: int = 0
    frames_rejected: int = 0
    stale_events: int = 0
    reboots: int = 0
    skipped_plans: int = 0
    plans_without_frame: int = 0          # planned after frame_wait_s without that frame


@dataclass
class UavSample:
    t_s: float
    north_m: float
    east_m: float
    speed_m_s: float
    course_rad: float

    def as_array(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m, self.speed_m_s, self.course_rad])


class Daemon:
    """The loop around one link, one controller and one vehicle."""

    def __init__(self, link, cfg, prior, settings: DaemonSettings | None = None,
                 wall_clock=time.monotonic):
        from bridge import codec, detections, fields, profiles
        from bridge.clock import VehicleClock
        from guidance.controller import GuidanceController
        from guidance.thrust import ThrustModel

        self.codec, self.detections, self.fields = codec, detections, fields
        self.link = link
        self.cfg = cfg
        self.settings = st = settings or DaemonSettings()
        self.profile = profiles.PROFILES[st.profile]
        self.wall = wall_clock
        self.clock = VehicleClock()
        self.ctl = GuidanceController(cfg, prior)
        self.thrust = ThrustModel.from_config(cfg)
        self.assembler = detections.FrameAssembler()
        self.counters = DaemonCounters()
        self.cmd_period_s = 1.0 / st.command_rate_hz
        self._boot_zero_s = 0.0           # timeline time of boot time 0
        self._rate = deque()              # (wall_s, vehicle_s) when now_s advanced
        self._rate_guess = 1.0
        self._last_rx_wall: float | None = None
        self._fresh = False
        self._stale_since: float | None = None
        self._states: deque = deque(maxlen=STATE_HISTORY)
        self._lpn_seen = False
        self._gpi_warned = False
        o = cfg.origin
        self.origin = fields.GeoOrigin(o.lat_deg, o.lon_deg, o.alt_amsl_m)
        self._frame_t: dict[int, float] = {}
        self._next_cmd_s: float | None = None
        self._last_cmd_ctrl: tuple | None = None
        self._stream_since_s: float | None = None
        self._next_hb_v: float | None = None
        self._next_hb_wall = 0.0
        self._vehicle_hb = None
        self._mode_tries = 0
        self._mode_next_s = 0.0
        self._mode_done = False
        self._in_mode: bool | None = None
        self._rates_asked = False
        self._last_speed_cmd: float | None = None
        self._next_status_s: float | None = None
        self._stop = False
        self.energy_reported_wh: float | None = None
        self.samples: list = []
        self.plans: list = []
        self._unfinished: list = []       # plans whose latency waits for the rate
        self.events: list = []

    # ---- the loop -----------------------------------------------------------------------
    def stop(self) -> None:
        self._stop = True

    def warm_up(self) -> None:
        """Throw-away tracker steps and a plan, so the first real ones are not slowed; then
        the objects made so far (modules, compiled code) are left out of garbage collection,
        which keeps its pauses short while planning."""
        self.ctl.warm_up(np.array([0.0, 0.0, self.cfg.uav.initial_speed_m_s, 0.0]))
        gc.collect()
        gc.freeze()

    def run(self, until=None) -> None:
        """Loop until ``stop()`` (or ``until()`` returns True)."""
        while not self._stop and not (until is not None and until()):
            self.step(self.wall() + 0.05)

    def step(self, deadline_s: float) -> None:
        msg = self.link.recv(deadline_s)
        if msg is not None:
            self._handle(msg)
        self._service()

    # ---- receiving ----------------------------------------------------------------------
    def _handle(self, msg) -> None:
        codec = self.codec
        mtype = msg.get_type()
        try:
            value = codec.decode(msg)
        except self.fields.FieldError as e:
            d = self.counters.rejected_fields
            d[mtype] = n = d.get(mtype, 0) + 1
            if n <= 3 or n % 100 == 0:
                log.info("rejected %s (%d so far): %s", mtype, n, e)
            return
        if value is None:
            return
        stamp = None
        if mtype in STAMPED:
            stamp = value.time_boot_s
        elif mtype == "DETECTION_FRAME":
            stamp = value.time_boot_s
        if stamp is not None and not self._stamp(stamp):
            return
        if mtype == "HEARTBEAT":
            if msg.get_srcComponent() == self.settings.target_component:
                self._on_vehicle_heartbeat(value)
        elif mtype == "LOCAL_POSITION_NED":
            self._lpn_seen = True
            self._add_state(value.time_boot_s, value.north_m, value.east_m, value.vn_m_s,
                            value.ve_m_s)
        elif mtype == "GLOBAL_POSITION_INT" and not self._lpn_seen:
            if not self._gpi_warned:
                self._gpi_warned = True
                log.warning("no LOCAL_POSITION_NED from the vehicle: using GLOBAL_POSITION_INT "
                            "about the configured origin (%.6f, %.6f), which must be the "
                            "origin of the camera's local frame", self.origin.lat_deg,
                            self.origin.lon_deg)
            north, east, _ = self.origin.to_ned(value.lat_deg, value.lon_deg, value.alt_amsl_m)
            self._add_state(value.time_boot_s, north, east, value.vn_m_s, value.ve_m_s)
        elif mtype == "BATTERY_STATUS":
            if value.energy_consumed_wh is not None:
                self.energy_reported_wh = value.energy_consumed_wh
        elif mtype == "COMMAND_ACK":
            key = f"{value.command}:{value.result}"
            self.counters.acks[key] = self.counters.acks.get(key, 0) + 1
            if value.result != codec.MAV_RESULT_ACCEPTED:
                log.info("command %d refused by the vehicle (result %d)", value.command,
                         value.result)
        elif mtype == "DETECTION_FRAME":
            self._frame_t[value.frame_seq] = self._timeline(value.time_boot_s)
            self._on_frame_part(value)
        elif mtype == "DETECTION":
            self._on_frame_part(value)

    def _add_state(self, boot_s, north_m, east_m, vn_m_s, ve_m_s) -> None:
        """A UAV state sample: position, ground speed and course (the paper's V and theta)."""
        self._states.append(UavSample(self._timeline(boot_s), north_m, east_m,
                                      math.hypot(vn_m_s, ve_m_s), math.atan2(ve_m_s, vn_m_s)))

    def _timeline(self, boot_s: float) -> float:
        return boot_s + self._boot_zero_s

    def _stamp(self, boot_s: float) -> bool:
        """Feed a stamp to the clock; False if it is unusable. Handles start and reboots."""
        try:
            before = self.clock.now_s
            reading = self.clock.update(boot_s)
        except self.fields.FieldError as e:
            d = self.counters.rejected_fields
            d["clock"] = d.get("clock", 0) + 1
            log.info("rejected a time stamp: %s", e)
            return False
        wall = self.wall()
        self._last_rx_wall = wall
        if not self._fresh:
            if self._stale_since is not None:
                log.info("t=%.2f s: telemetry back after %.1f s: commanding again",
                         reading.t_s, wall - self._stale_since)
                self._event(reading.t_s, "telemetry back")
                self._rate.clear()                 # the pause is not a rate
            self._fresh = True
            self._stale_since = None
        if reading.rebooted or not self.ctl.started:
            self._boot_zero_s = reading.t_s - reading.boot_s
            if reading.rebooted:
                self.counters.reboots += 1
                log.info("t=%.2f s: vehicle time went back to %.2f s: the vehicle rebooted; "
                         "restarting the tracker from the cue", reading.t_s, reading.boot_s)
                self._event(reading.t_s, "reboot")
                self.assembler = self.detections.FrameAssembler()
                self._frame_t.clear()
                self._states.clear()
                self._rate.clear()
            else:
                log.info("t=%.2f s: first telemetry; mission clock starts", reading.t_s)
            self.ctl.start(reading.t_s, self._boot_zero_s)
            self._next_cmd_s = reading.t_s
            self._next_hb_v = reading.t_s
            self._next_status_s = reading.t_s + self.settings.status_every_s
            self._stream_since_s = None
        if before is None or self.clock.now_s > before:
            self._rate.append((wall, self.clock.now_s))
            while len(self._rate) > 2 and wall - self._rate[0][0] > RATE_WINDOW_S:
                self._rate.popleft()
        return True

    def _event(self, t_s: float | None, what: str) -> None:
        """A logged state change, with the UNIX time the tlog's records are stamped in."""
        self.events.append({"t_s": t_s, "unix_s": time.time(), "event": what})

    def _on_vehicle_heartbeat(self, hb) -> None:
        first = self._vehicle_hb is None
        self._vehicle_hb = hb
        if first:
            log.info("vehicle: type %d, autopilot %d, custom mode %d, %s", hb.mav_type,
                     hb.autopilot, hb.custom_mode, "armed" if hb.armed else "disarmed")
            if hb.autopilot != self.profile.autopilot:
                log.warning("the vehicle's autopilot id is %d, the %s profile expects %d",
                            hb.autopilot, self.profile.name, self.profile.autopilot)
        in_mode = self.profile.in_control_mode(hb)
        if self._in_mode and not in_mode:
            log.info("vehicle left the %s control mode (custom mode %d): its attitude targets "
                     "are ignored until it returns; not asking again", self.profile.name,
                     hb.custom_mode)
            self._mode_done = True
        elif in_mode and self._in_mode is False:
            log.info("vehicle in the %s control mode", self.profile.name)
        if in_mode:
            self._mode_done = True
        self._in_mode = in_mode

    def _on_frame_part(self, part) -> None:
        done = self.assembler.add(part)
        if done is None:
            return
        t = self._frame_t.pop(done.header.frame_seq, None)
        if t is None or not self.ctl.started:
            return
        self.counters.frames += 1
        if not self.ctl.add_frame(done.to_tracker_frame(t)):
            self.counters.frames_rejected += 1
            log.info("tracker rejected the frame at t=%.2f s: %s", t,
                     self.ctl.tracker.stats.last_rejection)

    # ---- the schedule -------------------------------------------------------------------
    def _vehicle_now(self, wall: float | None = None) -> float:
        """Vehicle time now: the newest stamp plus the wall time since, at the recent rate."""
        if not self._rate:
            return self.clock.now_s or 0.0
        w_last, v_last = self._rate[-1]
        if len(self._rate) >= 2:
            w0, v0 = self._rate[0]
            if w_last - w0 > 0.05:
                self._rate_guess = (v_last - v0) / (w_last - w0)
        return v_last + ((wall if wall is not None else self.wall()) - w_last) * self._rate_guess

    def _rate_known(self) -> bool:
        return len(self._rate) >= 3 and self._rate[-1][0] - self._rate[0][0] >= RATE_MIN_SPAN_S

    def _service(self) -> None:
        wall = self.wall()
        st = self.settings
        if self._fresh and self._last_rx_wall is not None \
                and wall - self._last_rx_wall > st.stale_after_s:
            self._fresh = False
            self._stale_since = self._last_rx_wall
            self.counters.stale_events += 1
            log.info("t=%.2f s: no telemetry for %.1f s: stopped commanding",
                     self.clock.now_s, st.stale_after_s)
            self._event(self.clock.now_s, "telemetry lost")
        if self._fresh and self.ctl.started:
            now = self.clock.now_s
            skipped = self.ctl.skip_to(now)
            if skipped:
                self.counters.skipped_plans += skipped
                log.info("t=%.2f s: %d plan instant(s) passed without telemetry; planning "
                         "for %.2f s", now, skipped, self.ctl.next_plan_s)
            self._sample(now)
            self._maybe_plan(now)
            self._command(now)
            self._modes_and_rates(now)
            self._finish_latencies()
            if now >= self._next_status_s:
                self._status(now)
        self._heartbeat(wall)

    def _frame_wait_over(self, t_s: float, now: float) -> bool:
        return not self.ctl.wait_for(t_s) or now >= t_s + self.settings.frame_wait_s

    def _sample(self, now: float) -> None:
        ctl = self.ctl
        while now >= ctl.next_sample_s - 1e-9 and self._frame_wait_over(ctl.next_sample_s, now):
            t = ctl.next_sample_s
            means, _ = ctl.estimate(t)
            self.samples.append({"t_s": t, "boot_s": t - self._boot_zero_s,
                                 "means": means[:, :2].tolist()})
            ctl.next_sample_s = t + ctl.step_s

    def _state_at(self, t_s: float) -> UavSample | None:
        """The state sample at t_s, else the latest before it, else None."""
        best = None
        for s in self._states:
            if s.t_s <= t_s + 1e-6 and (best is None or s.t_s > best.t_s):
                best = s
        return best

    def _maybe_plan(self, now: float) -> None:
        ctl = self.ctl
        t_p = ctl.next_plan_s
        if now < t_p - 1e-9 or not self._frame_wait_over(t_p, now):
            return
        sample = self._state_at(t_p)
        if sample is None:
            return
        uav = sample.as_array()
        if t_p - sample.t_s > 1e-6:                      # predict the gap with the model
            from guidance.models.kinematics import uav_step

            accel, bank = ctl.control_at(sample.t_s) or (0.0, 0.0)
            u = self.cfg.uav
            n, e, v, h = uav_step(*uav, accel, bank, t_p - sample.t_s, u.min_speed_m_s,
                                  u.max_speed_m_s)
            uav = np.array([n, e, v, h])
        if ctl.wait_for(t_p):
            self.counters.plans_without_frame += 1
        w0 = self.wall()
        plan = ctl.make_plan(t_p, uav)
        w1 = self.wall()
        v1 = self._vehicle_now(w1)
        self._send_command(max(t_p, v1))
        self._next_cmd_s = t_p + self.cmd_period_s * math.floor((v1 - t_p) / self.cmd_period_s
                                                                 + 1.0)
        self.plans.append({"t_s": t_p, "ms": (w1 - w0) * 1e3, "latency_s": None,
                           "wait_ms": (w0 - self._rate[-1][0]) * 1e3 if self._rate else None,
                           "missed": None, "frames_per_step": plan.frames_per_step,
                           "cost": float(plan.result.cost), "evals": int(plan.result.n_evals),
                           "uav": uav.tolist(), "controls": plan.controls.tolist()})
        # when its first command left, in vehicle time: the newest stamp then, plus the wall
        # time since it came, at the vehicle-to-wall rate (worked out later if not known yet:
        # the first plan, the first after a pause)
        anchor = self._rate[-1] if self._rate else (w1, self.clock.now_s)
        self._unfinished.append((len(self.plans) - 1, anchor, w1))
        self._finish_latencies()

    def _finish_latencies(self, final: bool = False) -> None:
        if not self._unfinished or not (final or self._rate_known()):
            return
        self._vehicle_now()                                   # refresh the rate
        for i, (w_anchor, v_anchor), w_end in self._unfinished:
            p = self.plans[i]
            p["latency_s"] = v_anchor + (w_end - w_anchor) * self._rate_guess - p["t_s"]
            p["missed"] = p["latency_s"] > self.settings.plan_deadline_s
            if p["missed"]:
                log.info("t=%.2f s: plan late by %.2f s of vehicle time (%.1f ms of wall time)",
                         p["t_s"], p["latency_s"] - self.settings.plan_deadline_s, p["ms"])
        self._unfinished.clear()

    def _command(self, now: float) -> None:
        ctl = self.ctl
        if ctl.plan is None or self._next_cmd_s is None or now < self._next_cmd_s - 1e-9:
            return
        tau = self._next_cmd_s + self.cmd_period_s * math.floor(
            (now - self._next_cmd_s) / self.cmd_period_s + 1e-9)       # latest tick <= now
        if tau >= ctl.next_plan_s - 1e-9:
            return                                     # that tick waits for the new plan
        self._send_command(tau)
        self._next_cmd_s = tau + self.cmd_period_s

    def _send_command(self, tau: float) -> None:
        codec, st = self.codec, self.settings
        accel, bank = self.ctl.control_at(tau)
        last = self._states[-1] if self._states else None
        u = self.cfg.uav
        speed = u.initial_speed_m_s if last is None else last.speed_m_s
        if last is not None:          # the speed expected halfway through this command
            speed += accel * (tau - last.t_s + 0.5 * self.cmd_period_s)
        speed = min(max(speed, u.min_speed_m_s), u.max_speed_m_s)
        thrust = self.thrust.throttle(accel, speed)
        msg = codec.encode_attitude_target(
            max(tau - self._boot_zero_s, 0.0), bank, thrust, target_system=st.target_system,
            target_component=st.target_component, type_mask=self.profile.type_mask)
        if self.link.send(msg):
            self.counters.commands_sent += 1
            if self._stream_since_s is None:
                self._stream_since_s = tau
        if self.profile.name == "ardupilot" and (accel, bank) != self._last_cmd_ctrl:
            target = round(min(max(speed + accel * self.ctl.step_s, u.min_speed_m_s),
                               u.max_speed_m_s), 1)
            if target != self._last_speed_cmd:
                self._send_long(self.profile.change_speed(st.target_system, st.target_component,
                                                          target, abs(accel)))
                self._last_speed_cmd = target
        self._last_cmd_ctrl = (accel, bank)

    def _send_long(self, msg) -> None:
        if self.link.send(msg):
            self.counters.other_commands_sent += 1

    def _modes_and_rates(self, now: float) -> None:
        st, codec = self.settings, self.codec
        if self._vehicle_hb is None or (self.ctl.plan is None and now < self.ctl.t0_s + 1.0):
            return                         # the first plan goes first
        if st.request_rates and not self._rates_asked:
            self._rates_asked = True
            for name, hz in TELEMETRY_RATES_HZ.items():
                self._send_long(codec.encode_set_message_interval(
                    st.target_system, st.target_component, codec.MSG_ID[name], hz))
        if not st.set_mode or self._mode_done or self._in_mode or now < self._mode_next_s:
            return
        if self.profile.name == "px4" and (self._stream_since_s is None
                                           or now - self._stream_since_s < PX4_PRESTREAM_S):
            return
        if self._mode_tries >= MODE_TRIES:
            log.warning("the vehicle did not enter the %s control mode after %d requests; "
                        "switch it by hand", self.profile.name, MODE_TRIES)
            self._mode_done = True
            return
        self._mode_tries += 1
        self._mode_next_s = now + MODE_RETRY_S
        log.info("t=%.2f s: asking the vehicle for its %s control mode (custom mode %d)", now,
                 self.profile.name, self.profile.mode_custom)
        self._send_long(self.profile.set_mode(st.target_system, st.target_component))

    def _heartbeat(self, wall: float) -> None:
        codec = self.codec
        now = self.clock.now_s
        due = (self._fresh and self._next_hb_v is not None and now >= self._next_hb_v) or \
            (not self._fresh and wall >= self._next_hb_wall)
        if not due:
            return
        self.link.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                              codec.MAV_AUTOPILOT_INVALID, 0, 0))
        self._next_hb_wall = wall + self.settings.heartbeat_period_s
        if self._fresh and now is not None:
            self._next_hb_v = now + self.settings.heartbeat_period_s

    def _status(self, now: float) -> None:
        self._next_status_s = now + self.settings.status_every_s
        means, covs = self.ctl.estimate(now)
        sd = ", ".join(f"{math.sqrt(np.trace(c[:2, :2])):.0f}" for c in covs)
        log.info("t=%.0f s: %d plans (%d late), %d commands, %d frames, track sd %s m",
                 now, len(self.plans), sum(bool(p["missed"]) for p in self.plans),
                 self.counters.commands_sent, self.counters.frames, sd)

    # ---- the record ---------------------------------------------------------------------
    def summary(self) -> dict:
        self._finish_latencies(final=True)
        ms = [p["ms"] for p in self.plans]
        lat = [p["latency_s"] for p in self.plans]
        return {
            "plans": len(self.plans),
            "plan_ms_median": float(np.median(ms)) if ms else None,
            "plan_ms_max": float(np.max(ms)) if ms else None,
            "plan_latency_s_median": float(np.median(lat)) if lat else None,
            "plan_latency_s_max": float(np.max(lat)) if lat else None,
            "deadline_misses": int(sum(bool(p["missed"]) for p in self.plans)),
            "plan_deadline_s": self.settings.plan_deadline_s,
            "energy_reported_wh": self.energy_reported_wh,
            "tracker_restarts": self.ctl.restarts,
            "tracker": asdict(self.ctl.tracker.stats) if self.ctl.tracker else None,
            "clock": {"reboots": self.clock.reboots, "reordered": self.clock.reordered},
            "assembler": {"completed": self.assembler.completed,
                          "dropped_incomplete": self.assembler.dropped_incomplete,
                          "duplicates": self.assembler.duplicates},
            "link": self.link.counters.snapshot(),
            "signing": None if (s := self.link.signing_counters()) is None else asdict(s),
            **asdict(self.counters),
        }

    def write_record(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps({"summary": self.summary(), "samples": self.samples,
                                          "plans": self.plans, "events": self.events}))
