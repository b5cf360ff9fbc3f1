"""The in-process closed loop: reproducible, sane metrics, both modes."""

import numpy as np
import pytest

from guidance.config import ConfigError, config_from_dict
from guidance.mission import run_mission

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


def test_metrics_are_physical():
    r = run_mission(_cfg(), 1)
    duration = 80.0
    floor_wh = 98.333 * duration / 3600.0      # wings level at 16 m/s
    ceil_wh = 135.0 * duration / 3600.0        # 25 m/s at 30 deg (table value)
    assert floor_wh - 1e-6 <= r.energy_wh <= ceil_wh
    assert r.plans == duration / 4.0
    assert 0.0 <= r.observed_pct[0] <= 100.0
    assert r.error_m_mean >= 0.0


@pytest.mark.parametrize("n_targets", [1, 2])
def test_robust_mode_tracks_at_500_m(n_targets):
    r = run_mission(_cfg(scenario={"n_targets": n_targets}), 2)
    assert r.all_observed
    assert r.error_m_mean < 30.0


def test_finer_physics_step_and_camera_rate():
    cfg = _cfg(sim={"physics_dt_s": 0.5}, camera={"frame_period_s": 1.0})
    r = run_mission(cfg, 5)
    assert r.plans == 20 and r.all_observed


def test_physics_step_must_divide_the_periods():
    with pytest.raises(ConfigError, match="sim.physics_dt_s"):     # refused by the config
        _cfg(sim={"physics_dt_s": 0.3})


def test_history_records_the_run():
    r = run_mission(_cfg(), 0, record=True)
    h = r.history
    assert h["uav"].shape == (40, 4) and h["targets"].shape == (40, 1, 4)
    assert np.all(np.isfinite(h["means"]))
