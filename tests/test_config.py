"""The strict configuration loader: errors name the key and what is allowed; defaults = SPEC."""

from __future__ import annotations

import math

import pytest

from guidance.config import Config, ConfigError, config_from_dict, load_config, with_overrides

pytestmark = pytest.mark.unit


def _error(data) -> str:
    with pytest.raises(ConfigError) as exc:
        config_from_dict(data)
    return str(exc.value)


def test_config_error_is_value_error():
    assert issubclass(ConfigError, ValueError)


@pytest.mark.parametrize("data,path", [
    ({"scenario": {"altitudee_m": 500}}, "scenario.altitudee_m"),
    ({"planner": {"horizon": 6}}, "planner.horizon"),
    ({"bogus": 1}, "bogus"),
])
def test_unknown_key(data, path):
    msg = _error(data)
    assert msg.startswith(f"{path}:")
    assert "unknown key" in msg
    assert "allowed" in msg


def test_unknown_key_lists_allowed_keys():
    msg = _error({"scenario": {"altitudee_m": 500}})
    assert "altitude_m" in msg.split("allowed", 1)[1]


@pytest.mark.parametrize("data,path,what", [
    ({"scenario": {"altitude_m": "high"}}, "scenario.altitude_m", "number"),
    ({"scenario": {"altitude_m": True}}, "scenario.altitude_m", "number"),
    ({"scenario": {"altitude_m": None}}, "scenario.altitude_m", "number"),
    ({"scenario": {"altitude_m": [500]}}, "scenario.altitude_m", "number"),
    ({"scenario": {"n_targets": 1.5}}, "scenario.n_targets", "integer"),
    ({"planner": {"horizon_steps": "6"}}, "planner.horizon_steps", "integer"),
    ({"mode": 3}, "mode", "string"),
    ({"scenario": 5}, "scenario", "mapping"),
])
def test_wrong_type(data, path, what):
    msg = _error(data)
    assert msg.startswith(f"{path}:")
    assert what in msg


def test_int_accepted_for_float():
    cfg = config_from_dict({"scenario": {"altitude_m": 200}})
    assert cfg.scenario.altitude_m == 200.0
    assert isinstance(cfg.scenario.altitude_m, float)


@pytest.mark.parametrize("data,path,allowed,got", [
    ({"scenario": {"altitude_m": -100.0}}, "scenario.altitude_m", "> 0", "-100"),
    ({"scenario": {"altitude_m": 0.0}}, "scenario.altitude_m", "> 0", "got 0"),
    ({"uav": {"max_bank_deg": 95.0}}, "uav.max_bank_deg", "<= 60", "95"),
    ({"uav": {"max_bank_deg": -5.0}}, "uav.max_bank_deg", ">= 0", "-5"),
    ({"planner": {"horizon_steps": 0}}, "planner.horizon_steps", ">= 1", "got 0"),
    ({"camera": {"p_detect": 1.5}}, "camera.p_detect", "<= 1", "1.5"),
    ({"camera": {"p_detect": 0.0}}, "camera.p_detect", "> 0", "got 0"),
    ({"mode": "fast"}, "mode", "paper, robust", "fast"),
    ({"planner": {"kind": "magic"}}, "planner.kind", "nbo", "magic"),
])
def test_out_of_range(data, path, allowed, got):
    msg = _error(data)
    assert msg.startswith(f"{path}:")
    assert allowed in msg
    assert got in msg                                    # and it says what it got


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_rejected(value):
    msg = _error({"scenario": {"altitude_m": value}})
    assert msg.startswith("scenario.altitude_m:")


def test_cross_checks():
    msg = _error({"uav": {"min_speed_m_s": 20.0, "max_speed_m_s": 18.0}})
    assert msg.startswith("uav.max_speed_m_s:")
    msg = _error({"planner": {"replan_period_s": 3.0}})
    assert msg.startswith("planner.replan_period_s:")
    # a camera so wide that a 60 deg bank would lift the footprint's edge above the horizon
    msg = _error({"uav": {"max_bank_deg": 60.0}, "camera": {"sensor_width_mm": 20.0}})
    assert msg.startswith("uav.max_bank_deg:")


def test_load_config_errors_name_the_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("scenario:\n  altitude_m: -5\n")
    with pytest.raises(ConfigError, match=r"^scenario\.altitude_m: must be > 0"):
        load_config(path)
    path.write_text("uav:\n  max_bank_deg: 91\n")
    with pytest.raises(ConfigError, match=r"^uav\.max_bank_deg: must be <= 60"):
        load_config(path)
    path.write_text("planner:\n  lambda3: 1\n")
    with pytest.raises(ConfigError, match=r"^planner\.lambda3: unknown key"):
        load_config(path)


def test_load_config_unreadable(tmp_path):
    missing = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(missing)
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path)                       # a directory


@pytest.mark.parametrize("text", ["scenario: [1, 2\n", "a: b: c\n", "scenario:\n\t- x\n"])
def test_load_config_invalid_yaml(tmp_path, text):
    path = tmp_path / "broken.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(path)


def test_load_config_top_level_not_mapping(tmp_path):
    path = tmp_path / "list.yaml"
    path.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must be a mapping"):
        load_config(path)


def test_load_config_roundtrip(tmp_path):
    path = tmp_path / "ok.yaml"
    path.write_text("mode: paper\nscenario:\n  altitude_m: 200\n  n_targets: 2\n"
                    "planner:\n  lambda2: 5\n")
    cfg = load_config(path)
    assert cfg.mode == "paper"
    assert cfg.scenario.altitude_m == 200.0 and cfg.scenario.n_targets == 2
    assert cfg.planner.lambda2 == 5.0
    assert cfg.planner.horizon_steps == 6                    # untouched keys keep defaults
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert load_config(empty) == Config()
    assert config_from_dict(cfg.to_dict()) == cfg


def test_with_overrides():
    cfg = with_overrides(Config(), {"scenario.altitude_m": 1000, "mode": "paper"})
    assert cfg.scenario.altitude_m == 1000.0 and cfg.mode == "paper"
    with pytest.raises(ConfigError, match=r"^scenario\.altitude_m:"):
        with_overrides(Config(), {"scenario.altitude_m": -1})
    with pytest.raises(ConfigError, match="unknown key"):
        with_overrides(Config(), {"scenario.nope": 1})


def test_defaults_are_spec_pinned():
    cfg = config_from_dict({})
    assert cfg == Config()
    assert cfg.mode == "robust"
    u = cfg.uav
    assert (u.min_speed_m_s, u.max_speed_m_s) == (16.0, 25.0)
    assert u.max_bank_deg == 30.0 and u.max_bank_rad == pytest.approx(math.radians(30.0))
    assert u.max_accel_m_s2 == 2.0
    assert u.initial_speed_m_s == 20.0
    c = cfg.camera
    assert (c.sensor_width_mm, c.sensor_height_mm, c.focal_length_mm) == (5.0, 3.0, 5.3)
    assert c.p_detect == 1.0 and c.clutter_per_frame == 0.0
    assert (c.range_sigma_frac, c.angle_sigma_rad, c.r_eff_b_m) == (0.10, 0.01, 10.0)
    s = cfg.scenario
    assert s.altitude_m in (200.0, 500.0, 1000.0)
    assert s.duration_s == 400.0
    assert s.target_speed_m_s == 10.0
    assert s.target_spawn_radius_m == 200.0
    assert s.heading_spread_deg == 45.0
    assert s.init_pos_sigma_m == 10.0
    assert (s.init_pos_var_m2, s.init_vel_var_m2_s2) == (100.0, 50.0)
    assert cfg.tracker.accel_noise_var_m2_s4 == 0.1
    p = cfg.planner
    assert (p.step_s, p.horizon_steps, p.replan_period_s) == (2.0, 6, 4.0)
    assert p.wtp_gamma == 250.0
    assert (p.lambda1, p.lambda2) == (1.0, 0.0)
    o = cfg.origin
    assert (o.lat_deg, o.lon_deg, o.alt_amsl_m) == (39.0, -84.0, 300.0)
