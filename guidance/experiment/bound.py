"""The physical limit of "every target seen through the last 100 s" (issue 12, point 4).

No planner, whatever it knows, can see a target from farther than the camera reaches: at any
bank up to the limit, a ground point more than ``R = visible_reach_m`` from the point under
the UAV is out of every footprint. Nor can the UAV cover more ground than its top airspeed
(plus the wind) allows. So a run can end with every target seen in the last 100 s only if
there are frame times ``t_1 <= ... <= t_n`` in that window and an order of the targets in
which the UAV could go from within ``R`` of one target at its time to within ``R`` of the
next at its time: ``|p_a(t_a) - p_b(t_b)| - 2 R <= V (t_b - t_a)``. The targets fly straight
(the scenario's truth), so this is decided from the seed alone, with no flight.

It ignores turning, the time to get there first and the frame grid's phase, so it is
optimistic: a run it calls possible may still be lost; one it calls impossible is lost for
every planner. The share of runs it calls possible bounds what any planner can keep.
``planner.kind: clairvoyant`` (NBO on the true states) is the other side: what NBO's cost and
horizon achieve knowing the truth.

    python -m guidance.experiment.bound configs/two_targets.yaml --runs 100
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys

import numpy as np

from guidance.config import Config
from guidance.flight_metrics import LOST_WINDOW_S
from guidance.models.camera import CameraGeometry
from guidance.planner.cost import visible_reach_m
from sim_vehicle.vehicle import SimWorld


def reach_m(cfg: Config) -> float:
    """R: the farthest ground point any footprint of this camera, height and bank holds."""
    c = cfg.camera
    geo = CameraGeometry.from_sensor(c.sensor_width_mm, c.sensor_height_mm, c.focal_length_mm)
    return float(visible_reach_m(cfg.scenario.altitude_m, cfg.uav.max_bank_rad,
                                 geo.tan_half_w, geo.tan_half_h))


def window_times(cfg: Config) -> np.ndarray:
    """The frame times of the last ``LOST_WINDOW_S`` (the ones that keep a target "seen")."""
    end = cfg.scenario.duration_s
    period = cfg.camera.frame_period_s
    t = np.arange(0.0, end - 1e-9, period)
    return t[t >= end - LOST_WINDOW_S - 1e-9]


def all_seen_possible(cfg: Config, seed: int) -> bool:
    """Could any planner see every target of this run in its last 100 s (see above)?"""
    return possible_for(cfg, SimWorld(cfg, seed, dt_s=cfg.sim.physics_dt_s).targets)


def possible_for(cfg: Config, targets: np.ndarray) -> bool:
    """``all_seen_possible`` for the true targets (n, 4) = [x, y, vx, vy] at t = 0."""
    targets = np.asarray(targets, dtype=float)
    t = window_times(cfg)
    if len(t) == 0:
        return False
    pos = targets[None, :, :2] + t[:, None, None] * targets[None, :, 2:]  # (n_t, n, 2)
    speed = (cfg.uav.max_speed_m_s + cfg.scenario.wind_speed_m_s
             + 3.0 * cfg.scenario.gust_sigma_m_s)           # the fastest ground speed, about
    reach = 2.0 * reach_m(cfg)
    n = targets.shape[0]
    dt = t[None, :] - t[:, None]                                   # t_b - t_a, (i, j)
    for order in itertools.permutations(range(n)):
        # can[i]: the order's targets so far seen, the last at t[i]
        can = np.ones(len(t), dtype=bool)
        for a, b in itertools.pairwise(order):
            gap = np.linalg.norm(pos[:, None, a] - pos[None, :, b], axis=-1) - reach
            step = (dt >= 0.0) & (gap <= speed * dt + 1e-9)
            can = (can[:, None] & step).any(axis=0)
        if can.any():
            return True
    return False


def bound_rows(configs, seeds) -> list[dict]:
    """Per configuration (one altitude each, say): the share of ``seeds`` it calls possible."""
    out = []
    for cfg in configs:
        ok = [all_seen_possible(cfg, s) for s in seeds]
        out.append({"n_targets": cfg.scenario.n_targets, "altitude_m": cfg.scenario.altitude_m,
                    "runs": len(ok), "all_seen_possible_pct": 100.0 * float(np.mean(ok)),
                    "reach_m": reach_m(cfg)})
    return out


def main(argv=None) -> int:
    from guidance.argtypes import run_count
    from guidance.experiment.sweep import ExperimentError, load_sweep

    ap = argparse.ArgumentParser(prog="python -m guidance.experiment.bound",
                                 description="The share of a sweep's runs in which any "
                                             "planner could see every target in the last 100 s")
    ap.add_argument("sweep", metavar="FILE")
    ap.add_argument("--runs", type=run_count, default=None, metavar="N", help="seeds 0..N-1 "
                    "(default: the sweep's runs)")
    args = ap.parse_args(argv)
    try:
        sweep = load_sweep(args.sweep)
    except (ExperimentError, OSError) as e:
        print(f"bound: {e}", file=sys.stderr)
        return 2
    runs = sweep.runs if args.runs is None else args.runs
    cases = {}
    for sc in sweep.configs:                  # one per (targets, altitude, wind): the truth's
        c = sc.cfg.scenario
        cases.setdefault((c.n_targets, c.altitude_m, c.wind_speed_m_s), sc.cfg)
    rows = bound_rows(list(cases.values()), range(runs))
    for r in rows:
        print(f"{r['n_targets']} target(s), {r['altitude_m']:g} m (reach {r['reach_m']:.0f} m): "
              f"every target seen in the last {LOST_WINDOW_S:g} s possible in "
              f"{r['all_seen_possible_pct']:.0f} % of {r['runs']} runs")
    print(json.dumps(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
