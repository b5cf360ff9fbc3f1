"""Baseline guidance laws (guidance/planner/baselines.py) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.config import config_from_dict
from guidance.mission import run_mission
from guidance.models.camera import in_fov
from guidance.models.fuel import FuelTable
from guidance.models.kinematics import GRAVITY_M_S2, uav_step
from guidance.planner import Belief, PlanResult, make_planner
from guidance.planner.baselines import (
    BASELINES,
    VectorFieldOrbitPlanner,
    orbit_off_axis_rad,
    standoff_radius_m,
)

COV = np.diag([100.0, 100.0, 50.0, 50.0])


def _planner(kind, **scenario):
    cfg = config_from_dict({"planner": {"kind": kind}, "scenario": scenario})
    return cfg, make_planner(cfg)


def _belief(uav, targets, covs=None):
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    if covs is None:
        covs = np.repeat(COV[None], len(targets), axis=0)
    return Belief(np.asarray(uav, dtype=float), targets, np.asarray(covs, dtype=float))


@pytest.mark.unit
@pytest.mark.parametrize("kind", sorted(BASELINES))
def test_plan_result_shape_bounds_and_cost(kind):
    cfg, planner = _planner(kind, n_targets=2)
    b = _belief([0, 0, 20, 0.3], [[300, 100, 5, 5], [-200, 50, 0, 10]])
    res = planner.plan(b, None)
    assert isinstance(res, PlanResult)
    assert res.controls.shape == (cfg.planner.horizon_steps, 2)
    assert np.all(np.abs(res.controls[:, 0]) <= cfg.uav.max_accel_m_s2 + 1e-12)
    assert np.all(np.abs(res.controls[:, 1]) <= cfg.uav.max_bank_rad + 1e-12)
    assert math.isfinite(res.cost) and res.trajectory.shape == (cfg.planner.horizon_steps + 1, 4)
    again = planner.plan(b, res.controls)                   # deterministic, ignores warm start
    np.testing.assert_array_equal(again.controls, res.controls)


@pytest.mark.unit
def test_straight_level_energy_is_the_floor():
    """400 s wings level once at 16 m/s: 98.33 W, 10.93 Wh (SPEC)."""
    cfg, planner = _planner("straight_level")
    fuel = FuelTable.paper()
    n, e, v, h = 0.0, 0.0, 16.0, 0.7
    energy_j = 0.0
    for _ in range(100):                                    # replan every 4 s, 2 steps each
        res = planner.plan(_belief([n, e, v, h], [[500, 500, 10, 0]]), None)
        for accel, bank in res.controls[:2]:
            assert bank == 0.0
            energy_j += fuel.power_w(v, bank) * 2.0
            n, e, v, h = uav_step(n, e, v, h, accel, bank, 2.0, 16.0, 25.0)
    assert v == 16.0 and h == 0.7
    assert fuel.power_w(16.0, 0.0) == pytest.approx(98.0 + 1.0 / 3.0)   # 95 + 2/6 * 10 W
    assert energy_j / 3600 == pytest.approx((98.0 + 1.0 / 3.0) * 400 / 3600, rel=1e-12)
    assert round(energy_j / 3600, 2) == 10.93


@pytest.mark.scenario
def test_straight_level_mission_energy():
    """In the closed loop from 20 m/s: one 2 s step at 20 m/s, then 16 m/s: 10.93 Wh."""
    cfg = config_from_dict({"planner": {"kind": "straight_level"}})
    res = run_mission(cfg, 3)
    fuel = FuelTable.paper()
    expect = (fuel.power_w(20.0, 0.0) * 2.0 + fuel.power_w(16.0, 0.0) * 398.0) / 3600.0
    assert res.energy_wh == pytest.approx(expect, rel=1e-12)
    assert round(res.energy_wh, 2) == 10.93


@pytest.mark.unit
@pytest.mark.parametrize("kind", ["lead_pursuit", "greedy_worst"])
@pytest.mark.parametrize("east, sign", [(300.0, 1.0), (-300.0, -1.0)])
def test_pursuit_banks_toward_the_target_side(kind, east, sign):
    """Heading north, a target to the right (east) needs a right (positive) bank."""
    _, planner = _planner(kind)
    res = planner.plan(_belief([0, 0, 18, 0.0], [[400.0, east, 0, 0]]), None)
    assert np.sign(res.controls[0, 1]) == sign


@pytest.mark.unit
def test_lead_pursuit_leads_a_crossing_target():
    """A target dead ahead crossing to the east at 10 m/s: pure pursuit (greedy, one target)
    turns toward where it will be at the end of the step, lead pursuit toward where it will
    be LEAD_S later, so harder; a target at rest ahead gives wings level for both."""
    _, lead = _planner("lead_pursuit", altitude_m=200.0)
    _, pure = _planner("greedy_worst", altitude_m=200.0)
    b = _belief([0, 0, 16, 0.0], [[600.0, 0.0, 0.0, 10.0]])
    u_lead, u_pure = lead.plan(b).controls[0, 1], pure.plan(b).controls[0, 1]
    assert u_lead > u_pure > 0.0
    # bearing from the end of the step (32 m north) to the lead point (6 s x 10 m/s east)
    want = math.atan2(60.0, 600.0 - 32.0)
    assert u_lead == pytest.approx(math.atan(16.0 * want / (GRAVITY_M_S2 * 2.0)))
    rest = _belief([0, 0, 16, 0.0], [[600.0, 0.0, 0.0, 0.0]])
    assert lead.plan(rest).controls[0, 1] == pure.plan(rest).controls[0, 1] == 0.0


@pytest.mark.unit
def test_greedy_goes_for_the_most_uncertain_track():
    _, planner = _planner("greedy_worst", n_targets=2)
    covs = np.stack([COV, COV * 20.0])                      # the left one is the worst
    b = _belief([0, 0, 18, 0.0], [[400.0, 300.0, 0, 0], [400.0, -300.0, 0, 0]], covs)
    assert planner.plan(b).controls[0, 1] < 0.0


@pytest.mark.unit
@pytest.mark.parametrize("alt", [200.0, 500.0, 1000.0])
def test_standoff_radius_minimises_the_off_axis_angle(alt):
    radius = standoff_radius_m(alt, 16.0)
    grid = np.linspace(5.0, 2000.0, 20000)
    brute = grid[np.argmin([orbit_off_axis_rad(r, alt, 16.0) for r in grid])]
    assert radius == pytest.approx(brute, rel=2e-3)
    c = 16.0**2 / GRAVITY_M_S2
    assert orbit_off_axis_rad(radius, alt, 16.0) == pytest.approx(2 * math.atan(math.sqrt(c / alt)))


@pytest.mark.unit
@pytest.mark.parametrize("alt, visible", [(1000.0, True), (500.0, False), (200.0, False)])
def test_steady_orbit_visibility_with_the_exact_camera(alt, visible, geo):
    """On the steady clockwise orbit at the chosen radius, banked as the turn needs, the
    centre is in the camera's view at 1000 m and cannot be at 500 or 200 m (documented)."""
    radius = standoff_radius_m(alt, 16.0)
    bank = math.atan(16.0**2 / (GRAVITY_M_S2 * radius))
    # UAV north of the centre flying east (clockwise): the centre is to its right
    seen = in_fov(-radius, 0.0, alt, bank, 0.0, math.pi / 2, geo.tan_half_w, geo.tan_half_h)
    assert seen == visible


def _orbit_closed_loop(alt, target_vel, seconds=400.0, start=(700.0, -300.0)):
    cfg, planner = _planner("vector_field", altitude_m=alt)
    assert isinstance(planner, VectorFieldOrbitPlanner)
    n, e, v, h = start[0], start[1], 20.0, 0.0
    tgt = np.zeros(2)
    dist = []
    for _ in range(int(seconds / 2.0)):            # replan every step: apply u0 for 2 s
        res = planner.plan(_belief([n, e, v, h], [[tgt[0], tgt[1], *target_vel]]), None)
        accel, bank = res.controls[0]
        n, e, v, h = uav_step(n, e, v, h, accel, bank, 2.0, 16.0, 25.0)
        tgt = tgt + 2.0 * np.asarray(target_vel)
        dist.append(math.hypot(n - tgt[0], e - tgt[1]))
    return planner.radius_m, np.array(dist), v


@pytest.mark.unit
@pytest.mark.parametrize("alt", [500.0, 1000.0])
def test_vector_field_converges_to_the_standoff_circle(alt):
    radius, dist, v = _orbit_closed_loop(alt, (0.0, 0.0))
    tail = dist[-60:]                                       # the last 120 s
    assert np.all(np.abs(tail - radius) < 0.05 * radius), (radius, tail.min(), tail.max())
    assert v == 16.0                                        # at the frugal speed


@pytest.mark.unit
def test_vector_field_follows_a_moving_target():
    radius, dist, _ = _orbit_closed_loop(1000.0, (10.0, 0.0))
    tail = dist[-60:]
    assert abs(np.mean(tail) - radius) < 0.15 * radius
    assert np.max(tail) < 2.0 * radius
