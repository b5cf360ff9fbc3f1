"""The sim vehicle's pure core: the autopilot's timeout and loiter, the battery, the world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.config import config_from_dict
from sim_vehicle.vehicle import GUIDED, LOITER, Autopilot, Battery, SimWorld

pytestmark = pytest.mark.unit


@pytest.fixture
def cfg():
    return config_from_dict({"scenario": {"duration_s": 40.0}})


@pytest.fixture
def ap(cfg):
    return Autopilot(cfg)


DT = 0.02


def test_level_and_holding_before_the_first_target(ap):
    assert ap.control(0.5, 20.0, DT) == (0.0, 0.0, False)


def test_target_held_for_three_seconds_then_loiter(ap):
    ap.on_target(10.0, 0.3, takes_roll=True, takes_throttle=False)
    accel, bank, changed = ap.control(12.99, 20.0, DT)
    assert bank == 0.3 and accel == 0.0 and not changed          # no speed target: hold
    assert ap.control(13.0, 20.0, DT)[1] == 0.3                  # exactly 3 s: still held
    accel, bank, changed = ap.control(13.02, 21.0, DT)
    assert changed and ap.loitering and bank == pytest.approx(math.radians(20.0))
    assert accel == 0.0 and ap.loiter_entries == 1              # holds the speed it had
    accel, _, _ = ap.control(14.0, 20.0, DT)
    assert accel > 0.0                                          # back towards 21 m/s
    ap.on_target(20.0, -0.2, takes_roll=True, takes_throttle=False)
    _, bank, changed = ap.control(20.0, 20.0, DT)
    assert changed and not ap.loitering and bank == -0.2


def test_bank_clamped_axes_obeyed_and_thrust_never_taken(ap, cfg):
    ap.on_target(1.0, 1.2, takes_roll=True, takes_throttle=True)
    assert ap.control(1.0, 20.0, DT) == (0.0, pytest.approx(cfg.uav.max_bank_rad), False)
    assert ap.throttle_offered == 1                             # counted, not flown
    ap.on_target(2.0, 0.3, takes_roll=False, takes_throttle=False)
    accel, bank, _ = ap.control(2.0, 20.0, DT)
    assert bank == 0.0 and accel == 0.0


def test_speed_target_slews_then_answers_first_order_after_a_dead_time(ap, cfg):
    """Closed form: the ramp V_r(t) = V0 + s t up to the target (here 1 s at 2 m/s^2), seen
    after the dead time d, and dV/dt = (V_r(t - d) - V) / tau: nothing for d, then
    V -> V_target with the lag of a first-order system (ArduPlane SITL: d 0.6 s, tau 4.5 s)."""
    assert ap.set_speed(22.0, 2.0)
    v, t, log = 20.0, 0.0, []
    for _ in range(int(40.0 / DT)):
        a, _, _ = ap.control(t, v, DT)
        assert abs(a) <= cfg.uav.max_accel_m_s2
        log.append((t, a))
        v += a * DT
        t += DT
    assert all(a == 0.0 for tt, a in log if tt < ap.speed_delay_s - 1e-9)
    assert all(a > 0.0 for tt, a in log if ap.speed_delay_s + 1e-9 < tt < 10.0)
    assert ap.speed_ramp_m_s == pytest.approx(22.0)
    # 40 s is ~8.7 tau past the ramp: e^-8.7 of the 2 m/s step is left
    assert v == pytest.approx(22.0, abs=0.01)
    # one time constant after the ramp ends (1 s + d), about 63 % of the way, less the ramp's
    # own lag
    v_tau = 20.0 + sum(a * DT for tt, a in log if tt < 1.0 + ap.speed_delay_s + ap.speed_tau_s)
    assert 20.0 + 0.45 * 2.0 < v_tau < 20.0 + 0.70 * 2.0


def test_speed_and_height_commands_obey_the_mode_and_limits(ap, cfg):
    assert not ap.set_speed(40.0) and not ap.set_speed(10.0)    # outside 16..25 m/s
    assert ap.set_altitude(cfg.scenario.altitude_m)
    assert not ap.set_altitude(cfg.scenario.altitude_m + 50.0)  # this sim has no climb
    ap.mode = LOITER
    assert not ap.set_speed(22.0) and not ap.set_altitude(cfg.scenario.altitude_m)


def test_loiter_mode_ignores_targets(ap):
    ap.mode = LOITER
    assert not ap.on_target(1.0, 0.3, True, False) and ap.targets_ignored == 1
    assert ap.control(1.0, 20.0, DT)[1] == pytest.approx(math.radians(20.0))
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


def test_tick_and_loiter_bank_come_from_the_config(cfg):
    from guidance.config import ConfigError, with_overrides

    assert SimWorld(cfg, 0).dt_s == 0.02 and Autopilot(cfg).loiter_bank_rad == math.radians(20)
    fine = with_overrides(cfg, {"sim.vehicle_dt_s": 0.01, "sim.loiter_bank_deg": 12.5})
    w = SimWorld(fine, 0)
    assert w.dt_s == 0.01 and (w.frame_ticks, w.step_ticks) == (200, 200)
    w.advance(0.0, 0.0)
    assert w.t_s == 0.01
    ap = Autopilot(fine)
    assert ap.control(3.5, 20.0, 0.01)[1] == pytest.approx(math.radians(12.5))   # timed out
    steep = with_overrides(cfg, {"sim.loiter_bank_deg": 35.0})         # a valid config...
    with pytest.raises(ConfigError, match=r"^sim\.loiter_bank_deg: must be <= uav\.max_bank"):
        Autopilot(steep)                                    # ...that this vehicle cannot fly


def test_loiter_bank_flag_sets_the_config_key(tmp_path):
    from sim_vehicle.cli import build_parser, configuration

    path = tmp_path / "c.yaml"
    path.write_text("sim:\n  loiter_bank_deg: 15\n")
    parse = build_parser().parse_args
    assert configuration(parse(["--mavlink", "udp:127.0.0.1:14550"])).sim.loiter_bank_deg == 20.0
    assert configuration(parse(["--mavlink", "udp:127.0.0.1:14550", "--scenario", str(path)])) \
        .sim.loiter_bank_deg == 15.0
    assert configuration(parse(["--mavlink", "udp:127.0.0.1:14550", "--scenario", str(path),
                                "--loiter-bank-deg", "25"])).sim.loiter_bank_deg == 25.0
