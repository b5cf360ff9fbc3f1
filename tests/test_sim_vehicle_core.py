"""The sim vehicle's pure core: the autopilot's timeout and loiter, the battery, the world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.config import config_from_dict
from guidance.thrust import ThrustModel
from sim_vehicle.vehicle import GUIDED, LOITER, Autopilot, Battery, SimWorld

pytestmark = pytest.mark.unit


@pytest.fixture
def cfg():
    return config_from_dict({"scenario": {"duration_s": 40.0}})


@pytest.fixture
def ap(cfg):
    return Autopilot(cfg, ThrustModel.from_config(cfg))


def test_level_and_holding_before_the_first_target(ap):
    assert ap.control(0.5, 20.0) == (0.0, 0.0, False)


def test_target_held_for_three_seconds_then_loiter(ap):
    thrust = ap.thrust.throttle(1.5, 20.0)
    ap.on_target(10.0, 0.3, thrust, takes_roll=True, takes_throttle=True)
    accel, bank, changed = ap.control(12.99, 20.0)
    assert bank == 0.3 and accel == pytest.approx(1.5) and not changed
    assert ap.control(13.0, 20.0)[1] == 0.3                     # exactly 3 s: still held
    accel, bank, changed = ap.control(13.02, 21.0)
    assert changed and ap.loitering and bank == pytest.approx(math.radians(20.0))
    assert accel == 0.0 and ap.loiter_entries == 1              # holds the speed it had
    accel, _, _ = ap.control(14.0, 20.0)
    assert accel > 0.0                                          # back towards 21 m/s
    ap.on_target(20.0, -0.2, thrust, takes_roll=True, takes_throttle=True)
    _, bank, changed = ap.control(20.0, 20.0)
    assert changed and not ap.loitering and bank == -0.2


def test_bank_clamped_and_axes_obeyed(ap, cfg):
    ap.on_target(1.0, 1.2, 0.9, takes_roll=True, takes_throttle=True)
    assert ap.control(1.0, 20.0)[1] == pytest.approx(cfg.uav.max_bank_rad)
    ap.on_target(2.0, 0.3, 0.9, takes_roll=False, takes_throttle=False)
    accel, bank, _ = ap.control(2.0, 20.0)
    assert bank == 0.0 and accel == 0.0                         # roll and throttle not given


def test_loiter_mode_ignores_targets_and_speed_command(ap):
    ap.mode = LOITER
    assert not ap.on_target(1.0, 0.3, 0.5, True, True) and ap.targets_ignored == 1
    assert ap.control(1.0, 20.0)[1] == pytest.approx(math.radians(20.0))
    assert ap.set_speed(22.0) and not ap.set_speed(40.0)
    assert ap.control(2.0, 20.0)[0] == pytest.approx(1.0)      # (22 - 20) / 2 s
    ap.mode = GUIDED


def test_battery_units():
    b = Battery(voltage_v=14.8)
    for _ in range(3600):
        b.draw(148.0, 1.0)                 # 148 W for an hour at 14.8 V: 10 A
    assert b.energy_wh == pytest.approx(148.0)
    assert b.current_a == pytest.approx(10.0)
    assert b.consumed_mah == pytest.approx(10_000.0)
    assert b.remaining_pct == 0.0


def test_warm_up_leaves_the_random_stream_alone(cfg):
    a, b = SimWorld(cfg, 7), SimWorld(cfg, 7)
    a.warm_up()
    fa, _, _ = a.observe()
    fb, _, _ = b.observe()
    np.testing.assert_array_equal(fa.positions_ne_m, fb.positions_ne_m)
    assert a.uav == b.uav


def test_periods_must_fit_the_tick(cfg):
    from guidance.config import ConfigError, with_overrides

    with pytest.raises(ConfigError, match="camera.frame_period_s"):
        SimWorld(with_overrides(cfg, {"camera.frame_period_s": 0.03}), 0)
