"""The configuration checks itself: in code and at load, errors name the key and what is allowed."""

from __future__ import annotations

import dataclasses
import math
import typing
from pathlib import Path

import pytest
import yaml

from guidance.config import (
    CameraConfig,
    Config,
    ConfigError,
    SimConfig,
    UavConfig,
    config_from_dict,
    config_key,
    load_config,
    with_overrides,
)

pytestmark = pytest.mark.unit
DEFAULT_YAML = Path(__file__).resolve().parents[1] / "configs" / "default.yaml"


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


def test_load_config_errors_name_the_file_then_the_key(tmp_path):
    path = tmp_path / "bad.yaml"
    for text, key, allowed in [("scenario:\n  altitude_m: -5\n", "scenario.altitude_m", "> 0"),
                               ("uav:\n  max_bank_deg: 91\n", "uav.max_bank_deg", "<= 60"),
                               ("planner:\n  lambda3: 1\n", "planner.lambda3", "unknown key")]:
        path.write_text(text)
        with pytest.raises(ConfigError) as exc:
            load_config(path)
        assert str(exc.value).startswith(f"{path}: {key}: ")        # the path once, then the key
        assert allowed in str(exc.value) and str(path) not in str(exc.value)[len(str(path)):]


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
    with pytest.raises(ConfigError, match=r"^scenario\.nope: unknown configuration key"):
        with_overrides(Config(), {"scenario.nope": 1})


def test_defaults_pass_their_own_checks_and_convert_units():
    cfg = config_from_dict({})
    assert cfg == Config()
    assert isinstance(cfg.uav.max_bank_deg, float)
    assert cfg.uav.max_bank_rad == pytest.approx(math.radians(cfg.uav.max_bank_deg))


def _fields(cls):
    hints = typing.get_type_hints(cls)
    return [(f, hints[f.name]) for f in dataclasses.fields(cls)]


def _limited_keys():
    """(dotted key, section class, leaf, a value just outside its limits, what is allowed)."""
    out = []
    for section, tp in _fields(Config):
        if not dataclasses.is_dataclass(tp):
            continue
        for f, ftp in _fields(tp):
            m = f.metadata
            if m["lo"] is not None:
                below = m["lo"] if m["lo_open"] else m["lo"] - (1 if ftp is int else 1e-6)
                out.append((f"{section.name}.{f.name}", tp, f.name, below,
                            f"{'>' if m['lo_open'] else '>='} {m['lo']}"))
            if m["hi"] is not None:
                out.append((f"{section.name}.{f.name}", tp, f.name,
                            m["hi"] + (1 if ftp is int else 1e-6), f"<= {m['hi']}"))
            if m["choices"] is not None:
                out.append((f"{section.name}.{f.name}", tp, f.name, "bogus", "must be one of"))
    return out


LIMITED = _limited_keys()


def test_every_key_has_its_limits_checked():
    keyed = {key for key, *_ in LIMITED}
    assert len(keyed) >= 40 and "uav.max_accel_m_s2" in keyed
    assert {"sim.vehicle_dt_s", "sim.loiter_bank_deg", "daemon.plan_deadline_s"} <= keyed


@pytest.mark.parametrize("key,cls,leaf,value,allowed", LIMITED, ids=[x[0] for x in LIMITED])
def test_every_limit_refused_in_code_and_from_a_mapping(key, cls, leaf, value, allowed):
    with pytest.raises(ConfigError) as in_code:
        cls(**{leaf: value})
    section = key.split(".")[0]
    with pytest.raises(ConfigError) as loaded:
        config_from_dict({section: {leaf: value}})
    for exc in (in_code, loaded):
        assert str(exc.value).startswith(f"{key}: ") and allowed in str(exc.value)


def test_default_yaml_documents_every_key():
    """Every key of configs/default.yaml carries its reason: a comment on its line or just
    above it (sections are headings and need none)."""
    lines = DEFAULT_YAML.read_text().splitlines()
    keys = 0
    for i, line in enumerate(lines):
        body = line.split("#", 1)[0]
        if ":" not in body or not body.split(":", 1)[1].strip():
            continue                                     # a comment, blank, or a section
        keys += 1
        above = lines[i - 1].strip() if i else ""
        assert "#" in line or above.startswith("#"), f"undocumented: {line.strip()}"
    assert keys == len(_leaves(Config().to_dict()))


def _leaves(d, prefix=""):
    out = set()
    for k, v in d.items():
        out |= _leaves(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k}
    return out


# ---- the gaps of issue 9: each refused at load (with the file's path) and in code -----------

def _in_code(key, value):
    section, leaf = key.split(".")
    cls = type(getattr(Config(), section))
    return Config(**{section: cls(**{leaf: value})})


BAD_VALUES = [
    ("uav.max_accel_m_s2", 0, "uav.max_accel_m_s2: must be > 0.0, got 0"),
    ("uav.initial_speed_m_s", 40, "uav.initial_speed_m_s: must be within uav.min_speed_m_s to "
                                  "uav.max_speed_m_s (16.0 to 25.0), got 40"),
    ("uav.initial_speed_m_s", 10.5, "uav.initial_speed_m_s: must be within"),
    ("uav.min_speed_m_s", -5, "uav.min_speed_m_s: must be >= 1.0, got -5"),
    ("uav.max_speed_m_s", 15, "uav.max_speed_m_s: must be >= uav.min_speed_m_s (16.0)"),
    ("sim.physics_dt_s", 0.3, "sim.physics_dt_s: must divide planner.step_s (2.0 s) into whole "
                              "steps, got 0.3"),
    ("sim.physics_dt_s", 4.0, "sim.physics_dt_s: must divide planner.step_s"),
    ("sim.vehicle_dt_s", 0.03, "sim.vehicle_dt_s: must divide planner.step_s"),
    ("camera.frame_period_s", 0.03, "camera.frame_period_s: must be a whole multiple of "
                                    "sim.physics_dt_s (2.0 s), got 0.03"),
    ("planner.replan_period_s", 3.0, "planner.replan_period_s: must be a whole number"),
    ("uav.max_bank_deg", "30", "uav.max_bank_deg: must be a number, got '30'"),
    ("scenario.n_targets", 1.5, "scenario.n_targets: must be an integer"),
    ("daemon.plan_deadline_s", 0, "daemon.plan_deadline_s: must be > 0.0"),
    ("sim.loiter_bank_deg", 61, "sim.loiter_bank_deg: must be <= 60.0"),
    # issue 10: numbers that ran for ever, or flew outside the model, or crashed later
    ("scenario.duration_s", 1e6, "scenario.duration_s: must be <= 86400.0 (a day of vehicle "
                                 "time), got 1000000.0"),
    ("scenario.duration_s", 1e9, "scenario.duration_s: must be <= 86400.0"),
    ("scenario.duration_s", 1, "scenario.duration_s: must be at least one planning step "
                               "(planner.step_s, 2.0 s), got 1.0"),
    ("sim.physics_dt_s", 1e-6, "sim.physics_dt_s: must be >= 0.001 (1 kHz), got 1e-06"),
    ("sim.vehicle_dt_s", 1e-6, "sim.vehicle_dt_s: must be >= 0.001 (1 kHz to 20 Hz)"),
    ("uav.max_speed_m_s", 1e9, "uav.max_speed_m_s: must be <= 100.0, got 1000000000.0"),
    ("origin.lat_deg", 90, "origin.lat_deg: must be <= 85.0 (where GeoOrigin's flat-earth "
                           "frame holds), got 90.0"),
    ("origin.lat_deg", -90, "origin.lat_deg: must be >= -85.0"),
    ("planner.lambda2", 1e300, "planner.lambda2: must be <= 1000000.0"),
]


@pytest.mark.parametrize("key,value,message", BAD_VALUES)
def test_bad_value_refused_at_load_and_in_code(tmp_path, key, value, message):
    section, leaf = key.split(".")
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({section: {leaf: value}}))
    with pytest.raises(ConfigError) as loaded:
        load_config(path)
    assert str(loaded.value).startswith(f"{path}: {message}")
    with pytest.raises(ConfigError) as in_code:
        _in_code(key, value)
    assert str(in_code.value).startswith(message)
    with pytest.raises(ConfigError) as overridden:
        with_overrides(Config(), {key: value})
    assert str(overridden.value) == str(in_code.value)


def test_sections_in_code_are_checked_like_loaded_ones():
    assert UavConfig(max_bank_deg=30) == UavConfig()             # an int for a float key...
    assert isinstance(UavConfig(max_bank_deg=30).max_bank_deg, float)     # ...stored as float
    with pytest.raises(ConfigError, match=r"^uav: must be a UavConfig, got \{\}"):
        Config(uav={})
    with pytest.raises(ConfigError, match=r"^mode: must be one of paper, robust"):
        Config(mode="fast")
    with pytest.raises(ConfigError, match=r"^uav\.min_speed_m_s: must be >= 1\.0"):
        dataclasses.replace(UavConfig(), min_speed_m_s=0.5)
    ok = Config(uav=UavConfig(min_speed_m_s=10.0, max_speed_m_s=13.0, initial_speed_m_s=12.0),
                sim=SimConfig(physics_dt_s=0.5), camera=CameraConfig(frame_period_s=1.0))
    assert ok.uav.initial_speed_m_s == 12.0 and ok.sim.physics_dt_s == 0.5


# ---- one reader of dotted keys -----------------------------------------------------------

@pytest.mark.parametrize("dotted,message", [
    ("scenario.altitude_m", None),
    ("daemon.plan_deadline_s", None),
    ("scenario.nope", "scenario.nope: unknown configuration key (allowed in scenario: n_targets"),
    ("nope.x", "nope.x: unknown configuration key (allowed in the top level: mode, scenario"),
    ("mode.x", "mode.x: unknown configuration key (allowed in mode: none (not a section))"),
    ("scenario", "scenario: is a section; give one of its keys (n_targets, altitude_m"),
    ("", "'': must be a dotted configuration key"),
    (5, "5: must be a dotted configuration key"),
])
def test_config_key_is_the_one_reader_of_dotted_keys(dotted, message):
    from guidance.cli import parse_overrides
    from guidance.experiment.sweep import ExperimentError, sweep_from_dict

    if message is None:
        assert config_key(dotted) == tuple(dotted.split("."))
        return
    with pytest.raises(ConfigError) as exc:
        config_key(dotted)
    assert str(exc.value).startswith(message)
    with pytest.raises(ConfigError) as over:
        with_overrides(Config(), {dotted: 1})
    assert str(over.value) == str(exc.value)
    with pytest.raises(ExperimentError) as sweep:
        sweep_from_dict({"axes": {dotted: [1]}}, "s.yaml")
    assert str(sweep.value) == f"s.yaml: axes.{exc.value}"
    if isinstance(dotted, str) and dotted:
        with pytest.raises(ConfigError) as cli:
            parse_overrides([f"{dotted}=1"])
        assert str(cli.value) == f"--set {exc.value}"


# ---- issue 10: every number bounded, and what the config allows the code can do ----------

RULE_BOUNDED = {                  # keys whose upper bound is a rule tying them to another key
    "planner.replan_period_s",    # <= planner.horizon_steps x planner.step_s
    "sim.physics_dt_s",           # divides planner.step_s (<= 60)
}


def test_every_number_has_an_upper_bound():
    from guidance.config_fields import schema as _schema

    unbounded = []
    for section, tp, _ in _schema(Config):
        if not dataclasses.is_dataclass(tp):
            continue
        for name, kind, meta in _schema(tp):
            key = f"{section}.{name}"
            if kind in (int, float) and meta.get("hi") is None and key not in RULE_BOUNDED:
                unbounded.append(key)
    assert not unbounded


def test_physics_steps_of_an_in_process_run_are_capped():
    from guidance.config import MAX_PHYSICS_STEPS, ScenarioConfig

    dt = 0.001
    at_cap = ScenarioConfig(duration_s=MAX_PHYSICS_STEPS * dt)
    assert Config(scenario=at_cap, sim=SimConfig(physics_dt_s=dt)).scenario == at_cap
    with pytest.raises(ConfigError) as exc:
        Config(scenario=ScenarioConfig(duration_s=2000.0), sim=SimConfig(physics_dt_s=dt))
    assert str(exc.value) == (
        "sim.physics_dt_s: 2000 s of scenario.duration_s in steps of 0.001 s is 2e+06 physics "
        "steps; must be at most 1000000 (a longer step or a shorter run), got 0.001")


def test_every_origin_the_config_allows_the_geodetic_code_takes():
    """origin.lat_deg: 90 was accepted here and refused by GeoOrigin when the daemon started."""
    from bridge.fields import FieldError, GeoOrigin
    from guidance.config import OriginConfig
    from guidance.config_fields import schema as _schema

    bounds = {name: (meta["lo"], meta["hi"]) for name, _, meta in _schema(OriginConfig)}
    for lat in bounds["lat_deg"]:
        for lon in bounds["lon_deg"]:
            for alt in bounds["alt_amsl_m"]:
                OriginConfig(lat_deg=lat, lon_deg=lon, alt_amsl_m=alt)
                GeoOrigin(lat, lon, alt)               # raises FieldError if it cannot
    with pytest.raises(FieldError):                   # and the config's edge is GeoOrigin's
        GeoOrigin(math.nextafter(bounds["lat_deg"][1], 90.0), 0.0, 0.0)


# --------------------------------------------------------------------------- the default mode

def test_the_default_is_lookahead_at_1_400_and_the_paper_one_switch_away():
    assert (Config().mode, Config().planner.lambda2) == ("lookahead", 400.0)
    assert config_from_dict({}) == Config() == load_config(DEFAULT_YAML)
    for mode, ratio in (("paper", 0.0), ("robust", 0.0), ("lookahead", 400.0)):
        for doc in ({"mode": mode}, {"mode": mode, "planner": {"lambda2": "default"}}):
            cfg = config_from_dict(doc)
            assert cfg.planner.lambda2 == ratio and type(cfg.planner.lambda2) is float
            assert cfg.to_dict()["planner"]["lambda2"] == ratio     # the number, never the word
    assert config_from_dict({"mode": "paper", "planner": {"lambda2": 15}}).planner.lambda2 == 15.0
    assert "planner.lambda2: must be one of default or a number, got 'auto'" in \
        _error({"planner": {"lambda2": "auto"}})
    assert "planner.lambda2: must be >= 0.0, got -1.0" in _error({"planner": {"lambda2": -1}})
    assert "planner.lambda2: must be one of default or a number, got None" in \
        _error({"planner": {"lambda2": None}})


def test_a_new_mode_takes_its_own_ratio_only_where_the_ratio_was_the_old_modes():
    default = config_from_dict({})
    assert with_overrides(default, {"mode": "paper"}).planner.lambda2 == 0.0
    assert with_overrides(default, {"mode": "paper", "planner.lambda2": 5}).planner.lambda2 == 5.0
    paper = config_from_dict({"mode": "paper"})
    assert with_overrides(paper, {"mode": "lookahead"}) == default
    chosen = config_from_dict({"mode": "robust", "planner": {"lambda2": 20}})
    assert with_overrides(chosen, {"mode": "paper"}).planner.lambda2 == 20.0   # a choice stays
    assert with_overrides(default, {"scenario.altitude_m": 200}).planner.lambda2 == 400.0


def test_a_documents_own_keys_stay_and_its_missing_ones_take_the_resulting_defaults(tmp_path):
    from guidance.cli import resolve_config
    from guidance.config import document_with_overrides
    from guidance.experiment.sweep import sweep_from_dict

    given = {"mode": "lookahead", "planner": {"lambda2": 400}}
    assert document_with_overrides(given, {"mode": "robust"}).planner.lambda2 == 400.0
    assert document_with_overrides({}, {"mode": "robust"}).planner.lambda2 == 0.0
    assert given == {"mode": "lookahead", "planner": {"lambda2": 400}}       # not changed
    sw = sweep_from_dict({"base": given, "grids": [{"mode": ["robust", "paper"]}]})
    assert [c.cfg.planner.lambda2 for c in sw.configs] == [400.0, 400.0]
    sw = sweep_from_dict({"axes": {"mode": ["robust", "lookahead"]}})
    assert [c.cfg.planner.lambda2 for c in sw.configs] == [0.0, 400.0]
    path = tmp_path / "c.yaml"
    path.write_text("mode: lookahead\nplanner:\n  lambda2: 400\n")
    assert resolve_config(str(path), ["mode=paper"]).planner.lambda2 == 400.0
    path.write_text("mode: lookahead\n")
    assert resolve_config(str(path), ["mode=paper"]).planner.lambda2 == 0.0
    assert resolve_config(None, ["mode=paper"]).mode == "paper"
    with pytest.raises(ConfigError, match=r"^planner: must be a mapping of keys, got 5$"):
        document_with_overrides({"planner": 5}, {"planner.lambda2": 1})
    assert document_with_overrides({"planner": None}, {"planner.lambda2": 1}).planner.lambda2 \
        == 1.0                                               # a section left empty in YAML
