"""Wind in the planner (issue 11, item 2): the plan drifts with the wind it is given.

Oracles: the planner's roll-out in wind is the world's flight under the same controls and
wind (one ``uav_step``, stepped at the world's 0.02 s instead of the plan's 2 s: a stated
discretisation gap, checked against its closed form); the baselines' wind triangle gives a
ground velocity along the wanted direction at the airspeed; still air is unchanged whether
the planner is wind-aware or not, float for float; and in 8 m/s of wind the wind-aware plan
sees the target more often than the still-air plan on the same seeds (a slow test).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.config import config_from_dict, with_overrides
from guidance.controller import GuidanceController
from guidance.mission import run_mission
from guidance.models.kinematics import uav_step
from guidance.models.wind import wind_ne_m_s
from guidance.planner import Belief, CostModel, make_planner
from guidance.planner.baselines import air_heading
from guidance.sitl import default_config
from sim_vehicle.vehicle import SimWorld

pytestmark = pytest.mark.unit
WIND = wind_ne_m_s(8.0, math.radians(250.0))


def _belief(wind=(0.0, 0.0)):
    return Belief(np.array([0.0, 0.0, 20.0, 0.4]), np.array([[400.0, 100.0, 3.0, -2.0]]),
                  np.eye(4)[None] * 100.0, np.asarray(wind, float))


def test_the_roll_out_drifts_by_the_wind_it_is_given():
    cfg = config_from_dict({})
    controls = np.column_stack([np.linspace(-1.0, 1.0, 6), np.radians([20, 20, -10, 0, 25, 5])])
    model = CostModel.from_config(cfg)
    _, still, _ = model.problem(_belief()).rollout(controls)
    _, windy, _ = model.problem(_belief(WIND)).rollout(controls)
    t = np.arange(7) * cfg.planner.step_s
    # the air path is the same; over the ground the wind adds w t, exactly
    assert np.array_equal(windy[:, 2:], still[:, 2:])
    assert np.allclose(windy[:, :2] - still[:, :2], t[:, None] * WIND[None], atol=1e-9)


def test_the_roll_out_is_the_world_s_flight_in_the_same_wind():
    """The world steps the same model at 0.02 s, the plan at 2 s: straight and level the two
    agree to rounding; turning they differ by the Euler chord, and in wind by exactly the
    chord they differ by in still air (the wind's drift, w t, is the same in both)."""
    cfg = config_from_dict({})
    lo, hi = cfg.uav.min_speed_m_s, cfg.uav.max_speed_m_s
    model = CostModel.from_config(cfg)
    for bank in (0.0, math.radians(20.0)):
        controls = np.tile([0.0, bank], (6, 1))
        _, plan_w, _ = model.problem(_belief(WIND)).rollout(controls)
        _, plan_0, _ = model.problem(_belief()).rollout(controls)
        fine_w = fine_0 = (0.0, 0.0, 20.0, 0.4)
        for _ in range(600):                                     # 12 s at 0.02 s
            fine_w = uav_step(*fine_w, 0.0, bank, 0.02, lo, hi, WIND[0], WIND[1])
            fine_0 = uav_step(*fine_0, 0.0, bank, 0.02, lo, hi)
        assert np.allclose(np.subtract(fine_w[:2], fine_0[:2]), 12.0 * WIND, atol=1e-6)
        gap_w = np.subtract(plan_w[-1, :2], fine_w[:2])
        gap_0 = np.subtract(plan_0[-1, :2], fine_0[:2])
        assert np.allclose(gap_w, gap_0, atol=1e-6)
        if bank == 0.0:
            assert np.abs(gap_w).max() < 1e-6


def test_an_unaware_planner_plans_still_air_and_still_air_is_unchanged():
    cfg = default_config()
    for aware in (True, False):
        ctl = GuidanceController(with_overrides(cfg, {"planner.wind_aware": aware}),
                                 _prior(cfg))
        ctl.start(0.0)
        plan = ctl.make_plan(0.0, np.array([0.0, 0.0, 20.0, 0.4]), wind_ne_m_s=WIND)
        assert np.array_equal(plan.belief.wind_ne_m_s, WIND if aware else np.zeros(2))
    short = with_overrides(cfg, {"scenario.duration_s": 60.0})
    a = run_mission(short, 3)
    b = run_mission(with_overrides(short, {"planner.wind_aware": False}), 3)
    assert (a.energy_wh, a.error_m_mean, a.observed_pct) == \
        (b.energy_wh, b.error_m_mean, b.observed_pct)


def _prior(cfg):
    return SimWorld(cfg, 0).prior()


@pytest.mark.parametrize("wind_from_deg", [0.0, 90.0, 200.0, 315.0])
@pytest.mark.parametrize("aim_deg", [10.0, 135.0, -100.0])
def test_the_wind_triangle_flies_the_ground_track_at_the_airspeed(wind_from_deg, aim_deg):
    w = wind_ne_m_s(8.0, math.radians(wind_from_deg))
    g = (math.cos(math.radians(aim_deg)), math.sin(math.radians(aim_deg)))
    psi = air_heading(g, (-w[0], -w[1]), 20.0)
    ground = 20.0 * np.array([math.cos(psi), math.sin(psi)]) + w
    assert abs(ground[0] * g[1] - ground[1] * g[0]) < 1e-9       # along g ...
    assert ground @ np.array(g) > 0.0                            # ... forwards


def test_baselines_steer_the_ground_track_in_wind():
    """Lead pursuit toward a target straight ahead over the ground in a crosswind: the plan
    crabs into the wind, so its ground track stays on the line to the target."""
    cfg = with_overrides(default_config(), {"planner.kind": "lead_pursuit"})
    cross = np.array([0.0, 8.0])                                 # blowing towards the east
    belief = Belief(np.array([0.0, 0.0, 16.0, 0.0]), np.array([[3000.0, 0.0, 0.0, 0.0]]),
                    np.eye(4)[None] * 100.0, cross)
    plan = make_planner(cfg).plan(belief)
    east = plan.trajectory[:, 1]
    assert np.abs(east).max() < 30.0                             # 96 m of drift unheld
    assert plan.trajectory[2, 3] < -0.3                          # heading into the wind


@pytest.mark.slow
def test_in_8_m_s_of_wind_the_aware_plan_sees_the_target_more_often():
    """Seeds 0-2, one target at 500 m, 400 s, wind 8 m/s from a random direction per seed.
    Measured on this code (seeds 0-5): observed 73 % aware, 58 % unaware, 74 % in still air;
    mean error 3.7 m, 4.4 m and 4.4 m. Robust at 1:5, the mission it was measured on."""
    base = with_overrides(default_config(), {"mode": "robust", "planner.lambda2": 5.0})
    windy = with_overrides(base, {"scenario.wind_speed_m_s": 8.0,
                                  "scenario.wind_from_deg": "random"})
    unaware = with_overrides(windy, {"planner.wind_aware": False})
    res = {name: [run_mission(c, s) for s in range(3)]
           for name, c in (("still", base), ("aware", windy), ("unaware", unaware))}
    seen = {k: np.mean([r.observed_pct[0] for r in v]) for k, v in res.items()}
    err = {k: np.mean([r.error_m_mean for r in v]) for k, v in res.items()}
    print(f"\nwind 8 m/s, seeds 0-2: observed {seen}, error {err}")
    assert seen["aware"] >= seen["unaware"] + 5.0
    assert seen["aware"] >= seen["still"] - 8.0
    assert err["aware"] <= 1.3 * err["still"]
