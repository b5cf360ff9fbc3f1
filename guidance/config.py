"""Configuration: frozen dataclasses per part, built by one strict loader.

``load_config(path)`` reads YAML with ``yaml.safe_load``; unknown keys, wrong types and
out-of-range values fail at load with the key's path and what is allowed, for example
``planner.horizon_steps: must be >= 1, got 0``. Units are in the keys and converted once,
in the properties below. Every default is the SPEC's pinned value; see ``configs/default.yaml``
for the same values with the reasons next to them.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


class ConfigError(ValueError):
    """A configuration value is missing, unknown, of the wrong type or out of range."""


def _rng(lo=None, hi=None, lo_open=False, choices=None):
    return {"lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices}


def _f(default, **limits):
    return field(default=default, metadata=_rng(**limits))


@dataclass(frozen=True)
class UavConfig:
    min_speed_m_s: float = _f(16.0, lo=1.0, lo_open=False)
    max_speed_m_s: float = _f(25.0, lo=1.0)
    max_bank_deg: float = _f(30.0, lo=0.0, hi=60.0)
    max_accel_m_s2: float = _f(2.0, lo=0.0, hi=20.0)
    initial_speed_m_s: float = _f(20.0, lo=1.0)

    @property
    def max_bank_rad(self) -> float:
        return math.radians(self.max_bank_deg)


@dataclass(frozen=True)
class CameraConfig:
    sensor_width_mm: float = _f(5.0, lo=0.0, lo_open=True)
    sensor_height_mm: float = _f(3.0, lo=0.0, lo_open=True)
    focal_length_mm: float = _f(5.3, lo=0.0, lo_open=True)
    frame_period_s: float = _f(2.0, lo=0.0, lo_open=True)
    p_detect: float = _f(1.0, lo=0.0, hi=1.0, lo_open=True)
    clutter_per_frame: float = _f(0.0, lo=0.0, hi=50.0)
    range_sigma_frac: float = _f(0.10, lo=0.0, lo_open=True, hi=1.0)
    angle_sigma_rad: float = _f(0.01, lo=0.0, lo_open=True, hi=1.0)
    r_eff_b_m: float = _f(10.0, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class ScenarioConfig:
    n_targets: int = _f(1, lo=1, hi=8)
    altitude_m: float = _f(500.0, lo=0.0, lo_open=True, hi=10000.0)
    duration_s: float = _f(400.0, lo=0.0, lo_open=True)
    target_speed_m_s: float = _f(10.0, lo=0.0, hi=100.0)
    target_spawn_radius_m: float = _f(200.0, lo=0.0)
    heading_spread_deg: float = _f(45.0, lo=0.0, hi=180.0)
    init_pos_sigma_m: float = _f(10.0, lo=0.0)
    init_pos_var_m2: float = _f(100.0, lo=0.0, lo_open=True)
    init_vel_var_m2_s2: float = _f(50.0, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class TrackerConfig:
    accel_noise_var_m2_s4: float = _f(0.1, lo=0.0, lo_open=True)
    gate_prob: float = _f(0.999, lo=0.5, hi=0.999999)
    neg_info_points: int = _f(256, lo=16, hi=4096)


@dataclass(frozen=True)
class PlannerConfig:
    kind: str = _f("nbo", choices=("nbo", "slsqp", "lead_pursuit", "vector_field",
                                    "greedy_worst", "straight_level"))
    step_s: float = _f(2.0, lo=0.0, lo_open=True)
    horizon_steps: int = _f(6, lo=1, hi=20)
    replan_period_s: float = _f(4.0, lo=0.0, lo_open=True)
    lambda1: float = _f(1.0, lo=0.0)
    lambda2: float = _f(0.0, lo=0.0)
    wtp_gamma: float = _f(250.0, lo=0.0)
    pvis_rings: int = _f(4, lo=1, hi=16)
    pvis_per_ring: int = _f(8, lo=3, hi=64)
    seed: int = _f(0, lo=0)


@dataclass(frozen=True)
class SimConfig:
    physics_dt_s: float = _f(2.0, lo=0.0, lo_open=True)


@dataclass(frozen=True)
class OriginConfig:
    lat_deg: float = _f(39.0, lo=-90.0, hi=90.0)
    lon_deg: float = _f(-84.0, lo=-180.0, hi=180.0)
    alt_amsl_m: float = _f(300.0, lo=-500.0, hi=9000.0)


@dataclass(frozen=True)
class Config:
    mode: str = _f("robust", choices=("paper", "robust"))
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    uav: UavConfig = field(default_factory=UavConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    origin: OriginConfig = field(default_factory=OriginConfig)

    def __post_init__(self):
        _check_cross(self)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _check_cross(cfg: Config) -> None:
    """Checks that tie several keys together."""
    if cfg.uav.max_speed_m_s < cfg.uav.min_speed_m_s:
        raise ConfigError(
            f"uav.max_speed_m_s: must be >= uav.min_speed_m_s ({cfg.uav.min_speed_m_s}), "
            f"got {cfg.uav.max_speed_m_s}")
    tan_w = cfg.camera.sensor_width_mm / (2 * cfg.camera.focal_length_mm)
    if math.radians(cfg.uav.max_bank_deg) + math.atan(tan_w) >= math.pi / 2:
        raise ConfigError(
            f"uav.max_bank_deg: must leave the camera's edge below the horizon (bank + half "
            f"FOV < 90 deg, so < {90 - math.degrees(math.atan(tan_w)):.1f}), "
            f"got {cfg.uav.max_bank_deg}")
    ratio = cfg.planner.replan_period_s / cfg.planner.step_s
    if abs(ratio - round(ratio)) > 1e-9 or not 1 <= round(ratio) <= cfg.planner.horizon_steps:
        raise ConfigError(
            "planner.replan_period_s: must be a whole number of planner.step_s "
            f"(1 to horizon_steps steps), got {cfg.planner.replan_period_s}")


def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _check_value(path: str, value: Any, tp, meta: dict) -> Any:
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{path}: must be a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{path}: must be finite, got {value!r}")
    elif tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{path}: must be an integer, got {value!r}")
    elif tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{path}: must be a string, got {value!r}")
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(f"{path}: must be one of {', '.join(choices)}, got {value!r}")
    lo, hi = meta.get("lo"), meta.get("hi")
    if lo is not None:
        if meta.get("lo_open") and not value > lo:
            raise ConfigError(f"{path}: must be > {lo}, got {value}")
        if not meta.get("lo_open") and not value >= lo:
            raise ConfigError(f"{path}: must be >= {lo}, got {value}")
    if hi is not None and not value <= hi:
        raise ConfigError(f"{path}: must be <= {hi}, got {value}")
    return value


def _build(cls, data: Any, path: str):
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'config'}: must be a mapping, got {data!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"{path}.{unknown[0]}" if path else str(unknown[0])
        raise ConfigError(f"{where}: unknown key (allowed: {', '.join(fields)})")
    kwargs = {}
    for name, value in data.items():
        sub = f"{path}.{name}" if path else name
        tp = hints[name]
        if dataclasses.is_dataclass(tp):
            kwargs[name] = _build(tp, value, sub)
        else:
            kwargs[name] = _check_value(sub, value, tp, dict(fields[name].metadata))
    return cls(**kwargs)


def config_from_dict(data: dict | None) -> Config:
    """Build a checked ``Config`` from a plain mapping (missing keys take the defaults)."""
    return _build(Config, data, "")


def read_yaml(path: str | Path) -> Any:
    """The document of a YAML file (``yaml.safe_load``); an unreadable file or bad YAML is a
    one-line ``ConfigError`` naming the file."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None


def load_config(path: str | Path) -> Config:
    """Read and check a YAML configuration file."""
    return config_from_dict(read_yaml(path))


def with_overrides(cfg: Config, overrides: dict[str, Any]) -> Config:
    """A copy of ``cfg`` with dotted keys replaced (``{"scenario.altitude_m": 200}``), checked."""
    data = cfg.to_dict()
    for dotted, value in overrides.items():
        node = data
        parts = dotted.split(".")
        for part in parts[:-1]:
            if not isinstance(node.get(part), dict):
                raise ConfigError(f"{dotted}: unknown key")
            node = node[part]
        if parts[-1] not in node:
            raise ConfigError(f"{dotted}: unknown key (allowed: {', '.join(node)})")
        node[parts[-1]] = value
    return config_from_dict(data)


def whole_ticks(period_s: float, dt_s: float, key: str) -> int:
    """``period_s`` in ticks of ``dt_s``; a period that is not a whole multiple is refused."""
    n = period_s / dt_s
    if abs(n - round(n)) > 1e-9 or round(n) < 1:
        raise ConfigError(f"{key}: must be a whole multiple of the {dt_s} s physics step, "
                          f"got {period_s}")
    return int(round(n))


def frames_per_step(cfg: Config) -> int:
    """Camera frames per planning step: the planner's nominal update counts them (1 when the
    camera is slower than the planner or its period does not divide the step)."""
    dt = cfg.sim.physics_dt_s
    step_ticks = whole_ticks(cfg.planner.step_s, dt, "planner.step_s")
    frame_ticks = whole_ticks(cfg.camera.frame_period_s, dt, "camera.frame_period_s")
    return max(1, step_ticks // frame_ticks) if step_ticks % frame_ticks == 0 else 1
