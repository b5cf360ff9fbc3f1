"""The in-process closed loop: world, camera, tracker and planner, without MAVLink.

``run_mission(cfg, seed)`` flies one of the paper's runs and returns its metrics (SPEC,
"Metrics per run", computed by ``guidance.flight_metrics.run_metrics``). Time is kept in whole
physics ticks so that the camera, the planner and the metrics fall on exact multiples of
``sim.physics_dt_s``. At every planning step the order is: camera frame (taken with the bank
held over the step that just ended), tracker step, error sample, and every
``replan_period_s`` a new plan from the tracks predicted to now; then the plan's control for
the current step is applied until the next tick.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from guidance.config import Config, frames_per_step, whole_ticks
from guidance.flight_metrics import run_metrics
from guidance.models.fuel import FuelTable
from guidance.planner import Belief, make_planner, shift_plan
from guidance.tracker import Tracker
from sim_vehicle.world import Camera, make_scenario, step_targets, step_uav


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
                record_beliefs: bool = False) -> MissionResult:
    """Fly one run of ``cfg`` from ``seed``; ``record`` keeps the trajectories."""
    rng = np.random.default_rng(seed)
    dt = cfg.sim.physics_dt_s
    step_ticks = whole_ticks(cfg.planner.step_s, dt, "planner.step_s")
    frame_ticks = whole_ticks(cfg.camera.frame_period_s, dt, "camera.frame_period_s")
    replan_ticks = whole_ticks(cfg.planner.replan_period_s, dt, "planner.replan_period_s")
    n_ticks = int(round(cfg.scenario.duration_s / dt))

    scen = make_scenario(cfg, rng)
    uav, targets = scen.uav, scen.targets.copy()
    camera = Camera(cfg)
    tracker = Tracker(cfg, scen.track_means, scen.track_covs, 0.0)
    planner = make_planner(cfg, frames_per_step=frames_per_step(cfg))
    fuel = FuelTable.paper()
    replan_steps = replan_ticks // step_ticks

    n_t = len(targets)
    detected_log, frame_t = [], []
    errors = []
    energy_j = 0.0
    plan_s = []
    controls, plan_tick = None, 0
    hist = {"t_s": [], "uav": [], "targets": [], "means": [], "detected": [], "footprint": [],
            "beliefs": []}

    for i in range(n_ticks):
        t = i * dt
        if i % frame_ticks == 0:
            frame, detected = camera.observe(uav, targets, t, rng)
            tracker.step(t, frame)
            detected_log.append(detected)
            frame_t.append(t)
            if record:
                hist["detected"].append(detected.copy())
                hist["footprint"].append(frame.footprint_ne_m)
        if i % step_ticks == 0 or i % replan_ticks == 0:
            means, covs = tracker.predicted(t)
        if i % step_ticks == 0:
            errors.append(np.hypot(*(means[:, :2] - targets[:, :2]).T))
            if record:
                hist["t_s"].append(t)
                hist["uav"].append(uav.as_array())
                hist["targets"].append(targets.copy())
                hist["means"].append(means.copy())
        if i % replan_ticks == 0:
            belief = Belief(uav.as_array(), means, covs)
            warm = None if controls is None else shift_plan(controls, replan_steps)
            if record_beliefs:
                hist["beliefs"].append((belief, warm))
            t0 = time.perf_counter()
            result = planner.plan(belief, warm)
            plan_s.append(time.perf_counter() - t0)
            controls, plan_tick = result.controls, i
        k = (i - plan_tick) // step_ticks
        accel, bank = controls[min(k, len(controls) - 1)]
        energy_j += fuel.power_w(uav.speed_m_s, bank) * dt
        uav = step_uav(uav, accel, bank, dt, cfg)
        targets = step_targets(targets, dt)

    tracking = run_metrics(np.array(errors), np.array(detected_log, dtype=bool).reshape(-1, n_t),
                           np.array(frame_t), n_ticks * dt)
    plan_ms = np.array(plan_s) * 1e3
    if record:
        hist = {k: (np.array(v) if k != "beliefs" and v else v) for k, v in hist.items()}
    return MissionResult(
        seed=seed,
        energy_wh=energy_j / 3600.0,
        **tracking,
        plans=len(plan_s),
        plan_ms_mean=float(plan_ms.mean()),
        plan_ms_median=float(np.median(plan_ms)),
        plan_ms_max=float(plan_ms.max()),
        history=hist if (record or record_beliefs) else {},
    )
