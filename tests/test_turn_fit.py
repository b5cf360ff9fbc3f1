"""The airframe's turn factor k (``guidance.turn_fit``): fitted against a closed form, on a
recorded ArduPlane SITL flight (judged by how well it predicts the part of the flight it was
not fitted on), and carried into the planner's kinematics without changing k = 1."""

import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from guidance.config import Config, ConfigError, with_overrides
from guidance.models.kinematics import GRAVITY_M_S2, uav_step
from guidance.planner import Belief, CostModel, make_planner
from guidance.turn_fit import MIN_TURNING_S, PlanTurn, planned_turn_rad

pytestmark = pytest.mark.unit
DATA = Path(__file__).parent / "data" / "arduplane_plans.json"
STEP_S = 2.0


def plan_of(t_s, uav, controls, lo=16.0, hi=25.0):
    """A plan as the daemon keeps it: instant, controls (H, 2), trajectory (H + 1, 4)."""
    traj = [tuple(uav)]
    for accel, bank in controls:
        traj.append(uav_step(*traj[-1], accel, bank, STEP_S, lo, hi))
    return SimpleNamespace(t_s=t_s, controls=np.asarray(controls),
                           result=SimpleNamespace(trajectory=np.asarray(traj)))


def fly_plans(k, n_plans, rng, course_noise_rad=0.0):
    """An aircraft that flies k of every planned turn, under random plans 4 s apart: yields
    (plan, course at its instant) as the daemon sees them."""
    course = 0.0
    for i in range(n_plans):
        banks = rng.uniform(-0.45, 0.45, 6)
        accels = rng.uniform(-1.0, 1.0, 6)
        plan = plan_of(4.0 * i, (0.0, 0.0, 20.0, course), np.column_stack([accels, banks]))
        yield plan, course + course_noise_rad * rng.standard_normal()
        course = math.remainder(course + k * planned_turn_rad(plan, plan.t_s + 4.0, STEP_S),
                                2 * math.pi)


def fit_over(plans, setting="fit", commanding=True):
    turn = PlanTurn(setting, STEP_S)
    prev, ks = None, []
    for plan, course in plans:
        ks.append(turn.factor_at(prev, plan.t_s, course, commanding))
        prev = plan
    return turn, ks


def test_the_planned_turn_is_the_closed_form_sum_over_whole_steps():
    plan = plan_of(10.0, (0.0, 0.0, 20.0, 0.0), [[1.0, 0.2], [0.0, -0.1], [0.0, 0.3]] * 2)
    want = GRAVITY_M_S2 * STEP_S * (math.tan(0.2) / 20.0 + math.tan(-0.1) / 22.0)
    assert planned_turn_rad(plan, 14.0, STEP_S) == pytest.approx(want, rel=1e-12)
    assert planned_turn_rad(plan, 13.0, STEP_S) is None          # not a whole step
    assert planned_turn_rad(plan, 24.0, STEP_S) is None          # past the horizon


@pytest.mark.parametrize("k", [0.5, 0.62, 1.0, 1.2])
def test_the_fit_finds_the_factor_the_aircraft_flies(k):
    turn, ks = fit_over(fly_plans(k, 60, np.random.default_rng(0)))
    assert turn.fit.factor == pytest.approx(k, abs=1e-9)
    assert ks[0] == 1.0 and ks[-1] == pytest.approx(k, abs=1e-9)
    assert turn.fit.turning_s > MIN_TURNING_S


def test_noise_on_the_course_leaves_the_fit_within_three_percent():
    turn, _ = fit_over(fly_plans(0.62, 100, np.random.default_rng(1), math.radians(3.0)))
    assert turn.fit.factor == pytest.approx(0.62, rel=0.03)


def test_one_until_enough_turning_and_nothing_learnt_while_not_commanding():
    turn, ks = fit_over(fly_plans(0.6, 4, np.random.default_rng(2)))
    assert ks == [1.0] * 4 and turn.fit.factor is None and turn.fit.raw is not None
    turn, ks = fit_over(fly_plans(0.6, 60, np.random.default_rng(2)), commanding=False)
    assert set(ks) == {1.0} and turn.fit.raw is None      # the autopilot flew its own turns


def test_a_skipped_plan_instant_counts_the_earlier_plan_over_both_periods():
    """No plan at 8 s (late telemetry, say): the vehicle flies the 4 s plan's steps 2 and 3
    too, and the interval to the plan at 12 s is one sample of four steps."""
    banks = np.column_stack([np.zeros(6), [0.3, 0.4, 0.2, 0.4, -0.1, 0.0]])
    p0 = plan_of(4.0, (0.0, 0.0, 20.0, 0.1), banks)
    turned = 0.7 * planned_turn_rad(p0, 12.0, STEP_S)
    p1 = plan_of(12.0, (0.0, 0.0, 20.0, 0.1 + turned), banks)
    turn = PlanTurn("fit", STEP_S)
    turn.factor_at(None, 4.0, 0.1, True)
    turn.factor_at(p0, 12.0, 0.1 + turned, True)
    assert turn.fit.intervals == 1 and turn.fit.raw == pytest.approx(0.7, rel=1e-12)
    turn.factor_at(p1, 26.0, 0.0, True)                    # 14 s: past the plan's horizon
    assert turn.fit.intervals == 1


def test_a_fixed_setting_is_used_as_it_is_and_the_factor_is_clipped():
    _, ks = fit_over(fly_plans(0.6, 30, np.random.default_rng(4)), setting=0.8)
    assert set(ks) == {0.8}
    turn, _ = fit_over(fly_plans(3.0, 30, np.random.default_rng(4)))
    assert turn.fit.raw > 2.5 and turn.fit.factor == 1.5


def arduplane_plans():
    d = json.loads(DATA.read_text())
    return [(plan_of(p["t_s"], p["uav"], p["controls"], d["min_speed_m_s"], d["max_speed_m_s"]),
             p["uav"][3]) for p in d["plans"]]


def course_error_rms(pairs, k):
    """RMS of (flown - k planned) course change over each 4 s interval: how well a plan
    made with k predicts the vehicle's course at the next plan."""
    err = [math.remainder(c1 - c0, 2 * math.pi) - k * planned_turn_rad(p0, p1.t_s, STEP_S)
           for (p0, c0), (p1, c1) in zip(pairs, pairs[1:], strict=False)
           if abs(p1.t_s - p0.t_s - 4.0) < 1e-6]
    return math.sqrt(np.mean(np.square(err)))


def test_on_a_recorded_arduplane_flight_the_fit_predicts_the_unseen_half_better():
    """The real peer: 103 plans of ArduPlane SITL in GUIDED (tests/data, from the daemon's
    record). k is fitted on the first half of the flight; on the second half, which the fit
    never saw, plans made with it predict the vehicle's course 4 s on (the next plan's) far
    better than the paper's k = 1, and no worse than the best single k for that half."""
    pairs = arduplane_plans()
    half = len(pairs) // 2
    turn, _ = fit_over(pairs[1:half])           # the first interval is half under ArduPlane's own
    k = turn.fit.factor
    test = pairs[half:]
    rms_1, rms_k = course_error_rms(test, 1.0), course_error_rms(test, k)
    best = min(course_error_rms(test, c) for c in np.arange(0.3, 1.5, 0.01))
    print(f"ArduPlane SITL: k fitted {k:.3f} on {turn.fit.intervals} intervals; on the other "
          f"half the course 4 s on is off by {rms_1:.3f} rad (rms) at k = 1, {rms_k:.3f} rad "
          f"at the fit, {best:.3f} rad at the best k")
    assert 0.4 < k < 0.8                         # ArduPlane flies well under the planned turn
    assert rms_k < 0.5 * rms_1
    assert rms_k < best + 0.01


def test_the_kinematics_turn_k_times_as_fast_and_k_one_is_the_paper_bit_for_bit():
    v, bank, dt = 20.0, math.radians(20.0), 2.0
    _, _, _, h1 = uav_step(0.0, 0.0, v, 0.3, 0.0, bank, dt, 16.0, 25.0)
    _, _, _, hk = uav_step(0.0, 0.0, v, 0.3, 0.0, bank, dt, 16.0, 25.0, 0.0, 0.0, 0.67)
    assert h1 == 0.3 + GRAVITY_M_S2 * dt * math.tan(bank) / v          # exact, k = 1
    assert hk - 0.3 == pytest.approx(0.67 * (h1 - 0.3), rel=1e-12)


def test_the_planner_predicts_with_the_factor_it_was_given():
    cfg = Config()
    belief = Belief(np.array([0.0, 0.0, 20.0, 0.0]), np.array([[300.0, 200.0, 0.0, 0.0]]),
                    np.eye(4)[None] * 100.0)
    controls = np.tile([0.0, math.radians(25.0)], (cfg.planner.horizon_steps, 1))
    turns = {}
    for k in (1.0, 0.6):
        _, traj, _ = CostModel.from_config(cfg, turn_factor=k).problem(belief).rollout(controls)
        turns[k] = traj[-1, 3] - traj[0, 3]
    assert turns[0.6] == pytest.approx(0.6 * turns[1.0], rel=1e-9)
    # the planner answers a slower airframe with more bank for the same turn
    slow = make_planner(cfg, turn_factor=0.6).plan(belief)
    assert np.isfinite(slow.cost) and slow.controls.shape == controls.shape


def test_the_config_key_takes_fit_or_a_factor_in_bounds():
    assert Config().daemon.turn_rate_factor == 1.0
    for good in (0.7, "fit"):
        assert with_overrides(Config(), {"daemon.turn_rate_factor": good}).daemon \
            .turn_rate_factor == good
    for bad in (0.1, 2.0, "auto"):
        with pytest.raises(ConfigError, match="daemon.turn_rate_factor"):
            with_overrides(Config(), {"daemon.turn_rate_factor": bad})
