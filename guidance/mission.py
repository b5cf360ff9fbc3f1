"""The in-process closed loop: the simulated world and the daemon's core, without MAVLink.

``run_mission(cfg, seed)`` flies one of the paper's runs and returns its metrics (SPEC,
"Metrics per run", computed by ``guidance.flight_metrics.run_metrics``). It steps the sim's
world (``sim_vehicle.vehicle.SimWorld``: truth, camera, battery) and the guidance controller
(``guidance.controller.GuidanceController``: tracker, planner and their schedule, what the
daemon steps) in lockstep, one physics tick of ``sim.physics_dt_s`` at a time, with no wire
and no latency. At every tick: the camera frame when one is due (taken with the bank held over
the tick that just ended) into the tracker; an error sample when the controller's sample
instant has come; a plan when its plan instant has come; then the plan's control for the
tick, its energy and the step.

``observer`` callables see every plan (``guidance.controller.PlanStamp``: its instant, the
belief and warm start it was made from, its controls) as it is made; ``record`` keeps the
run's trajectories for a map.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from guidance.config import Config, whole_ticks
from guidance.controller import TIME_EPS_S, GuidanceController, PlanStamp
from guidance.flight_metrics import run_metrics
from guidance.tracker.truth import TruthTracker
from sim_vehicle.vehicle import SimWorld

PlanObserver = Callable[[PlanStamp], None]


@dataclass
class MissionResult:
    """Per-run metrics and, when asked for, the run's history."""

    seed: int
    energy_wh: float
    error_m_mean: float
    error_m_per_target: list
    observed_pct: list
    all_observed: bool
    lost_at_end: bool
    plans: int
    plan_ms_mean: float
    plan_ms_median: float
    plan_ms_max: float
    history: dict = field(default_factory=dict, repr=False)

    def metrics(self) -> dict:
        """The SPEC's per-run metrics (everything but the history)."""
        return {k: v for k, v in self.__dict__.items() if k != "history"}


def run_mission(cfg: Config, seed: int, record: bool = False,
                observer: PlanObserver | Iterable[PlanObserver] | None = None) -> MissionResult:
    """Fly one run of ``cfg`` from ``seed``; ``record`` keeps the trajectories, each
    ``observer`` is called with every plan."""
    observers = (observer,) if callable(observer) else tuple(observer or ())
    dt = cfg.sim.physics_dt_s
    for period_s, key in ((cfg.planner.step_s, "planner.step_s"),
                          (cfg.camera.frame_period_s, "camera.frame_period_s"),
                          (cfg.planner.replan_period_s, "planner.replan_period_s")):
        whole_ticks(period_s, dt, key)                 # refused unless whole ticks
    n_ticks = int(round(cfg.scenario.duration_s / dt))

    world = SimWorld(cfg, seed, dt_s=dt)
    prior = world.prior()
    ctl = GuidanceController(cfg, prior, knows_truth=True)
    ctl.start(0.0)
    if cfg.planner.kind == "clairvoyant":          # NBO on the truth: no tracker's errors
        ctl.tracker = TruthTracker(cfg, lambda: world.targets, prior.covs, 0.0)
    errors, detected, frame_t, plan_s = [], [], [], []
    hist = {"t_s": [], "uav": [], "targets": [], "means": [], "detected": [], "footprint": []}

    for _ in range(n_ticks):
        t = world.t_s
        if world.frame_due():
            frame, seen, _ = world.observe()
            ctl.add_frame(frame)
            detected.append(seen)
            frame_t.append(t)
            if record:
                hist["detected"].append(seen.copy())
                hist["footprint"].append(frame.footprint_ne_m)
        if t >= ctl.next_sample_s - TIME_EPS_S:
            means, _ = ctl.sample(t)
            errors.append(np.hypot(*(means[:, :2] - world.targets[:, :2]).T))
            if record:
                hist["t_s"].append(t)
                hist["uav"].append(world.uav.as_array())
                hist["targets"].append(world.targets.copy())
                hist["means"].append(means.copy())
        if t >= ctl.next_plan_s - TIME_EPS_S:
            t0 = time.perf_counter()
            plan = ctl.make_plan(t, world.uav.as_array(),        # the steady wind, known
                                 wind_ne_m_s=world.air.mean_ne_m_s)
            plan_s.append(time.perf_counter() - t0)
            for obs in observers:
                obs(plan)
        world.advance(*ctl.control_at(t))

    n_t = cfg.scenario.n_targets
    tracking = run_metrics(np.array(errors), np.array(detected, dtype=bool).reshape(-1, n_t),
                           np.array(frame_t), n_ticks * dt)
    plan_ms = np.array(plan_s) * 1e3
    return MissionResult(
        seed=seed,
        energy_wh=world.battery.energy_wh,
        **tracking,
        plans=len(plan_s),
        plan_ms_mean=float(plan_ms.mean()),
        plan_ms_median=float(np.median(plan_ms)),
        plan_ms_max=float(plan_ms.max()),
        history={k: np.array(v) if v else v for k, v in hist.items()} if record else {},
    )
