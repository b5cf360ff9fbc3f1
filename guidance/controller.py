"""The guidance controller: tracker and planner on vehicle time, no I/O (the daemon's core).

``GuidanceController`` is what ``guidance.daemon`` steps between receiving and sending; it never
reads a clock, a socket or a global random state, so it is also what ``run_mission`` drives in
lockstep with the sim's world (``guidance.mission``): one schedule for the daemon, the
in-process runs and the experiments. On vehicle seconds from the mission epoch ``t0``:

- camera frames go to the tracker as they arrive (``add_frame``);
- an estimate is sampled every planning step ``T`` (``t0 + k T``, ``next_sample_s``), after
  that instant's frame;
- a plan is made every ``replan_period_s`` (``t0 + 4 k`` by default), after that instant's
  frame, from the UAV state at that instant and the tracks predicted to it; its control ``k``
  applies over ``[t_plan + k T, t_plan + (k + 1) T)`` (``control_at``), so a plan that arrives
  late has lost the start of its first step, not shifted the whole plan;
- the planner's nominal update counts the frames of the last planning step
  (``frames_per_step``): one frame per step at the default camera rate, more when it is faster.

``wait_for(t)`` says whether the frame of instant ``t`` may still come: the camera's grid is
learnt from the frames seen (their interval), and a frame is waited for only when ``t`` is on
that grid (at most ``frame_wait_s`` of vehicle time, the daemon's business).

The tracker starts from a ``guidance.cue.Prior`` (the cue). When the vehicle reboots the
schedule starts over (``resume``) and the tracker from its own belief, carried over the time
the vehicle was away: the targets did not go back to where the cue put them.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from guidance.config import Config, ConfigError, with_overrides
from guidance.cue import CueError, Prior
from guidance.models.camera import CameraGeometry, footprint_corners_ned_m
from guidance.planner import Belief, PlanResult, make_planner, shift_plan
from guidance.tracker import Frame, Tracker

TIME_EPS_S = 1e-6            # two vehicle times this close are the same instant (stamps are ms)
FRAME_HISTORY = 64           # frames remembered for the camera grid and the per-step count


@dataclass(frozen=True)
class PlanStamp:
    """One plan: the instant it answers, its controls, and what it cost to make."""

    t_s: float
    controls: np.ndarray          # (H, 2) = (accel_m_s2, bank_rad)
    frames_per_step: int
    result: PlanResult
    speed_m_s: float = 0.0        # the UAV's speed at t_s, where the plan's speeds start
    belief: Belief | None = None  # what the planner was given: UAV state and tracks at t_s
    warm_start: np.ndarray | None = None     # (H, 2), the previous plan advanced to t_s


@dataclass(frozen=True)
class PlanJob:
    """A plan to make: the planner and what it is given (``GuidanceController.prepare_plan``).
    ``run`` touches nothing but these, so it may run on another thread."""

    t_s: float
    planner: object               # the planner of this instant's frames, height and turn
    belief: Belief
    warm_start: np.ndarray | None
    frames_per_step: int

    def run(self) -> PlanResult:
        return self.planner.plan(self.belief, self.warm_start)


class GuidanceController:
    """Tracker + planner + the replanning schedule, on vehicle seconds."""

    def __init__(self, cfg: Config, prior: Prior, knows_truth: bool = False):
        if cfg.planner.kind == "clairvoyant" and not knows_truth:
            raise ConfigError("planner.kind: clairvoyant plans on the true target states, "
                              "which only an in-process run knows (guidance mission, guidance "
                              "experiment); in flight use nbo or a baseline")
        self.cfg = cfg
        self.set_prior(prior)
        pl = cfg.planner
        self.step_s = pl.step_s
        self.replan_s = pl.replan_period_s
        self.replan_steps = int(round(pl.replan_period_s / pl.step_s))
        self.horizon = pl.horizon_steps
        self._planners: dict[int, object] = {}
        self.restarts = 0
        self.tracker: Tracker | None = None
        self.t0_s: float | None = None
        self.plan: PlanStamp | None = None

    def set_prior(self, prior: Prior) -> None:
        """The belief the next ``start`` begins from (the cue)."""
        if prior.n_targets != self.cfg.scenario.n_targets:
            raise CueError(f"the cue has {prior.n_targets} target(s), the configuration "
                           f"scenario.n_targets = {self.cfg.scenario.n_targets}")
        self.prior = prior

    # ---- life cycle ---------------------------------------------------------------------
    def start(self, t0_s: float, boot_zero_s: float = 0.0) -> None:
        """(Re)start the mission at vehicle time ``t0_s``: a new tracker from the prior (whose
        time is boot time, ``boot_zero_s`` being boot time 0 on the caller's timeline), no plan,
        the schedule anchored at ``t0_s``."""
        prior_t = min(boot_zero_s + self.prior.t_s, t0_s)
        self._begin(Tracker(self.cfg, self.prior.means, self.prior.covs, prior_t), t0_s)

    def resume(self, t0_s: float, away_s: float = 0.0) -> None:
        """Restart the mission at vehicle time ``t0_s`` after a reboot, the tracker from its
        belief predicted over ``away_s`` more (the vehicle time that passed unseen: the
        timeline carries on from its last stamp); from the prior if there is no tracker yet."""
        if self.tracker is None:
            self.start(t0_s)
            return
        means, covs = self.tracker.predicted(t0_s + away_s)       # x = F x, P = F P F' + Q
        self._begin(Tracker(self.cfg, means, covs, t0_s), t0_s)

    def _begin(self, tracker: Tracker, t0_s: float) -> None:
        if self.tracker is not None:
            self.restarts += 1
        self.tracker = tracker
        self.t0_s = t0_s
        self.plan: PlanStamp | None = None
        self.next_plan_s = t0_s
        self.next_sample_s = t0_s
        self._frame_times: deque = deque(maxlen=FRAME_HISTORY)

    @property
    def started(self) -> bool:
        return self.t0_s is not None

    def warm_up(self, uav: np.ndarray) -> None:
        """Pay the first-call costs (compiled kernels loading, caches) before the mission: a
        throw-away tracker folds an empty frame and one with a detection, and the planner plans
        from ``uav`` (4,), from over the first target and from a kilometre away."""
        c = self.cfg.camera
        geo = CameraGeometry.from_sensor(c.sensor_width_mm, c.sensor_height_mm,
                                         c.focal_length_mm)
        m = self.prior.means
        fp = footprint_corners_ned_m(m[0, 0], m[0, 1], self.cfg.scenario.altitude_m, 0.1, 0.0,
                                     geo.tan_half_w, geo.tan_half_h)
        tracker = Tracker(self.cfg, self.prior.means, self.prior.covs, 0.0)
        tracker.step(1.0, Frame(1.0, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
        tracker.step(2.0, Frame(2.0, m[:1, :2].copy(), np.eye(2)[None] * 25.0, fp))
        means, covs = tracker.predicted(3.0)
        uav = np.asarray(uav, float)
        over = np.array([m[0, 0], m[0, 1], uav[2], uav[3]])
        away = over + np.array([1000.0, 0.0, 0.0, 0.0])
        for u in (uav, over, away, uav):
            self.planner_for(1).plan(Belief(u, means, covs))

    # ---- frames -------------------------------------------------------------------------
    def add_frame(self, frame: Frame) -> bool:
        """Fold a camera frame into the tracker; False if the tracker rejected it."""
        ok = self.tracker.step(frame.t_s, frame)
        if ok:
            self._frame_times.append(frame.t_s)
        return ok

    @property
    def last_frame_s(self) -> float | None:
        return self._frame_times[-1] if self._frame_times else None

    def camera_period_s(self) -> float:
        """The interval of the last two frames, else the configured frame period."""
        ft = self._frame_times
        if len(ft) >= 2 and ft[-1] - ft[-2] > TIME_EPS_S:
            return ft[-1] - ft[-2]
        return self.cfg.camera.frame_period_s

    def wait_for(self, t_s: float) -> bool:
        """True while a frame at ``t_s`` is expected and has not been folded in yet."""
        last = self.last_frame_s
        if last is None:
            return True                        # no frame yet: the first one may be due now
        if last >= t_s - TIME_EPS_S:
            return False                       # it (or a later one) is in
        n = (t_s - last) / self.camera_period_s()
        return abs(n - round(n)) * self.camera_period_s() < 1e-3   # t_s on the camera grid

    def frames_per_step(self, t_s: float) -> int:
        """Frames folded in over the planning step ending at ``t_s``, (t_s - T, t_s]; while the
        frames seen span less than a step, the step over the camera period, rounded."""
        ft = self._frame_times
        if not ft or t_s - ft[0] < self.step_s - TIME_EPS_S:
            return max(1, round(self.step_s / self.camera_period_s()))
        lo = t_s - self.step_s + TIME_EPS_S
        return max(1, sum(1 for f in ft if lo < f <= t_s + TIME_EPS_S))

    # ---- estimates and plans -----------------------------------------------------------
    def estimate(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Track means (n, 4) and covariances (n, 4, 4) predicted to ``t_s``."""
        return self.tracker.predicted(t_s)

    def sample(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """The estimate of the sample instant ``t_s`` (``estimate``); the next sample is due a
        planning step later."""
        self.next_sample_s = t_s + self.step_s
        return self.estimate(t_s)

    def planner_for(self, frames_per_step: int, height_m: float | None = None,
                    turn_factor: float = 1.0, kind: str | None = None):
        """The planner for ``frames_per_step`` frames a step, a camera ``height_m`` above
        the ground (rounded to whole metres; None: the configured ``scenario.altitude_m``) and
        the airframe's turn factor (rounded to 0.01; ``guidance.turn_fit``); of another
        ``planner.kind`` than the configuration's if ``kind`` says so."""
        h = self.cfg.scenario.altitude_m if height_m is None else float(round(height_m))
        k = round(turn_factor, 2)
        key = (frames_per_step, h, k, kind)
        p = self._planners.get(key)
        if p is None:
            over = {} if h == self.cfg.scenario.altitude_m else {"scenario.altitude_m": h}
            if kind is not None:
                over["planner.kind"] = kind
            cfg = with_overrides(self.cfg, over) if over else self.cfg
            p = self._planners[key] = make_planner(cfg, frames_per_step, turn_factor=k)
        return p

    def make_plan(self, t_s: float, uav: np.ndarray, height_m: float | None = None,
                  turn_factor: float = 1.0, wind_ne_m_s=None, loiter_ne_m=None) -> PlanStamp:
        """Plan at instant ``t_s`` from the UAV state (4,) = (north_m, east_m, speed_m_s,
        heading_rad) at that instant (airspeed, air heading), with the camera at the measured
        ``height_m`` (None: the configured altitude), the airframe's turn factor and the wind
        (2,) to drift in (None, or ``planner.wind_aware`` false: still air); warm-started from
        the previous plan advanced to now. ``loiter_ne_m`` (north, east): an orbit about that
        point instead (the vector-field law; a lost target's ``loiter``).

        The same as ``install_plan(job, job.run())`` of ``job = prepare_plan(...)``: the
        daemon runs the job on a thread of its own between the two."""
        job = self.prepare_plan(t_s, uav, height_m, turn_factor, wind_ne_m_s, loiter_ne_m)
        return self.install_plan(job, job.run())

    def prepare_plan(self, t_s: float, uav: np.ndarray, height_m: float | None = None,
                     turn_factor: float = 1.0, wind_ne_m_s=None, loiter_ne_m=None) -> PlanJob:
        """``make_plan``'s first half: the belief at ``t_s`` and the planner, as a job that
        reads nothing of this controller's (the schedule moves on to the next instant)."""
        means, covs, weights, owner = self.tracker.planning_components(t_s)   # rings: parts
        kind = None
        if loiter_ne_m is not None:
            means = np.array([[loiter_ne_m[0], loiter_ne_m[1], 0.0, 0.0]])
            covs, kind = np.eye(4)[None], "vector_field"
            weights, owner = np.ones(1), np.zeros(1, dtype=int)
        warm = None
        if self.plan is not None:
            steps = int(round((t_s - self.plan.t_s) / self.step_s))
            warm = shift_plan(self.plan.controls, steps)
        fps = self.frames_per_step(t_s)
        wind = np.zeros(2) if wind_ne_m_s is None or not self.cfg.planner.wind_aware \
            else np.asarray(wind_ne_m_s, float)
        belief = Belief(np.asarray(uav, float), means, covs, wind, weights, owner)
        self.next_plan_s = t_s + self.replan_s
        return PlanJob(t_s, self.planner_for(fps, height_m, turn_factor, kind), belief, warm,
                       fps)

    def install_plan(self, job: PlanJob, result: PlanResult) -> PlanStamp:
        """``make_plan``'s second half: the job's result becomes the plan flown."""
        self.plan = PlanStamp(job.t_s, np.array(result.controls), job.frames_per_step, result,
                              float(job.belief.uav[2]), job.belief, job.warm_start)
        return self.plan

    def skip_to(self, now_s: float) -> int:
        """Move a schedule that fell behind ``now_s`` by more than a period to its latest
        instant <= now; the number of plan instants skipped."""
        skipped = 0
        while self.next_plan_s + self.replan_s <= now_s + TIME_EPS_S:
            self.next_plan_s += self.replan_s
            skipped += 1
        while self.next_sample_s + self.step_s <= now_s + TIME_EPS_S:
            self.next_sample_s += self.step_s
        return skipped

    def planned_speed_at(self, t_s: float) -> float | None:
        """The plan's speed at the end of the step that holds ``t_s``: the paper's
        ``V_{k+1} = clip(V_k + a_k T, V_min, V_max)`` from the plan's starting speed; None
        before the first plan."""
        if self.plan is None:
            return None
        u = self.cfg.uav
        k = math.floor((t_s - self.plan.t_s) / self.step_s + 1e-9)
        k = min(max(k, 0), len(self.plan.controls) - 1)
        v = self.plan.speed_m_s
        for accel in self.plan.controls[:k + 1, 0]:
            v = min(max(v + accel * self.step_s, u.min_speed_m_s), u.max_speed_m_s)
        return v

    def control_at(self, t_s: float) -> tuple[float, float] | None:
        """(accel_m_s2, bank_rad) of the current plan at ``t_s``; None before the first plan.

        Control k of a plan made at t_p applies over [t_p + k T, t_p + (k + 1) T); past the
        horizon the last control is held.
        """
        if self.plan is None:
            return None
        k = math.floor((t_s - self.plan.t_s) / self.step_s + 1e-9)
        k = min(max(k, 0), len(self.plan.controls) - 1)
        accel, bank = self.plan.controls[k]
        return float(accel), float(bank)
