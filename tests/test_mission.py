"""The in-process closed loop: reproducible, sane metrics, both modes."""

import numpy as np
import pytest

from guidance.config import ConfigError, config_from_dict
from guidance.mission import run_mission
from guidance.models.fuel import FuelTable

pytestmark = pytest.mark.scenario


def _cfg(**kw):
    base = {"scenario": {"duration_s": 80.0, "altitude_m": 500.0}}
    for k, v in kw.items():
        base.setdefault(k, {}).update(v) if isinstance(v, dict) else base.update({k: v})
    return config_from_dict(base)


def test_same_seed_same_run_other_seed_other_run():
    cfg = _cfg()
    a, b, c = run_mission(cfg, 3), run_mission(cfg, 3), run_mission(cfg, 4)
    assert a.metrics() | {"plan_ms_mean": 0, "plan_ms_median": 0, "plan_ms_max": 0} == \
        b.metrics() | {"plan_ms_mean": 0, "plan_ms_median": 0, "plan_ms_max": 0}
    assert a.energy_wh != c.energy_wh


def test_energy_is_table_one_over_the_flown_speeds():
    """An oracle outside the loop: ``straight_level`` plans full deceleration wings level, so
    the UAV slows from 20 m/s at 2 m/s^2 to 16 m/s and holds it; the energy is Table I's
    P(V, 0) over that speed profile, tick by tick at the speed each tick starts with."""
    cfg = _cfg(planner={"kind": "straight_level"}, sim={"physics_dt_s": 0.5})
    r = run_mission(cfg, 1)
    u, fuel, dt = cfg.uav, FuelTable.paper(), 0.5
    v, energy_j = u.initial_speed_m_s, 0.0
    for _ in range(int(80.0 / dt)):
        energy_j += fuel.power_w(v, 0.0) * dt                  # E += P(V, 0) dt
        v = max(v - u.max_accel_m_s2 * dt, u.min_speed_m_s)     # V += a dt, clipped
    assert r.energy_wh == pytest.approx(energy_j / 3600.0, rel=1e-12)
    assert r.plans == 20                                       # every 4 s of 80 s, on 0.5 s ticks


def test_tracking_metrics_are_those_of_the_recorded_run():
    """The SPEC's metrics recomputed from the run's own record with plain numpy: the error a
    time-average per target (a sample every 2 s step), then a mean over targets; observed a
    percent of the frames (every second here, so twice the samples); lost at the end: unseen
    in the last 100 s. Seed 1 sees both targets, then loses one."""
    cfg = _cfg(mode="paper", scenario={"n_targets": 2, "altitude_m": 200.0, "duration_s": 400.0},
               planner={"lambda2": 0.0}, sim={"physics_dt_s": 1.0}, camera={"frame_period_s": 1.0})
    r = run_mission(cfg, 1, record=True)
    h = r.history
    err = np.linalg.norm(h["means"][:, :, :2] - h["targets"][:, :, :2], axis=2)   # (200, 2)
    det = h["detected"]                                                          # (400, 2)
    assert err.shape == (200, 2) and det.shape == (400, 2)
    assert r.error_m_per_target == pytest.approx(err.mean(axis=0).tolist(), rel=1e-12)
    assert r.error_m_mean == pytest.approx(err.mean(), rel=1e-12)
    assert r.observed_pct == pytest.approx((100.0 * det.mean(axis=0)).tolist(), rel=1e-12)
    last_seen_s = [np.flatnonzero(d).max() * 1.0 for d in det.T]       # frame k at k s
    assert r.all_observed == bool(det.any(axis=0).all()) and r.all_observed
    assert r.lost_at_end == (min(last_seen_s) < 400.0 - 100.0) and r.lost_at_end


@pytest.mark.parametrize("n_targets", [1, 2])
def test_robust_mode_tracks_at_500_m(n_targets):
    r = run_mission(_cfg(scenario={"n_targets": n_targets}), 2)
    assert r.all_observed
    assert r.error_m_mean < 30.0


def test_finer_physics_step_and_camera_rate():
    cfg = _cfg(sim={"physics_dt_s": 0.5}, camera={"frame_period_s": 1.0})
    r = run_mission(cfg, 5)
    assert r.plans == 20 and r.all_observed


# run_mission before it became the controller in lockstep with the sim's world (the loop the
# experiments in docs/results were run with): seed 3, 60 s, ratio 1:5, 50 Hz physics
RECORDED = [
    ("robust", 1, 2.0, 1.8817304091932308, [4.1916976274473505], [70.0]),
    ("robust", 2, 2.0, 2.040651236270997, [15.064093697898873, 14.7600331891258],
     [40.0, 43.333333333333336]),
    ("paper", 1, 0.5, 1.722532978534051, [4.598589141957193], [65.83333333333333]),
    ("paper", 2, 2.0, 1.888199320935108, [159.1029429652011, 34.87294067565422],
     [23.333333333333332, 33.333333333333336]),
]


@pytest.mark.parametrize("mode,n_targets,frame_period_s,energy_wh,error_m,observed_pct",
                         RECORDED)
def test_the_loop_is_the_one_the_results_were_made_with(mode, n_targets, frame_period_s,
                                                        energy_wh, error_m, observed_pct):
    """The same scenario and frame draws, the same order of events on 0.02 s ticks (a sample
    every step, a plan every 4 s, frames at 0.5 or 2 s): the same floats (rel 1e-12 leaves
    room for summation order, not for a plan that moved by a tick)."""
    cfg = _cfg(mode=mode, scenario={"n_targets": n_targets, "duration_s": 60.0,
                                    "altitude_m": 500.0},
               planner={"lambda2": 5.0}, sim={"physics_dt_s": 0.02},
               camera={"frame_period_s": frame_period_s})
    r = run_mission(cfg, 3)
    assert r.energy_wh == pytest.approx(energy_wh, rel=1e-12)
    assert r.error_m_per_target == pytest.approx(error_m, rel=1e-12)
    assert r.observed_pct == pytest.approx(observed_pct, rel=1e-12)
    assert r.plans == 15


def test_physics_step_must_divide_the_periods():
    with pytest.raises(ConfigError, match="sim.physics_dt_s"):     # refused by the config
        _cfg(sim={"physics_dt_s": 0.3})


def test_history_records_the_run():
    r = run_mission(_cfg(), 0, record=True)
    h = r.history
    assert h["uav"].shape == (40, 4) and h["targets"].shape == (40, 1, 4)
    assert np.all(np.isfinite(h["means"]))
