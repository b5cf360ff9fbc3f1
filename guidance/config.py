"""Configuration: frozen dataclasses per part that check themselves, and one strict loader.

Every section checks its own values in ``__post_init__`` (type, range, and the rules that tie
keys together), so a configuration built in code is refused like one read from YAML, with the
key's dotted path and what is allowed: ``Config(uav=UavConfig(min_speed_m_s=-5))`` raises
``uav.min_speed_m_s: must be >= 1.0, got -5.0``. ``load_config(path)`` reads YAML with
``read_yaml`` (UTF-8, ``yaml.safe_load``'s types, no key given twice in a mapping), refuses
unknown keys and puts the file's path in front of every error it raises. ``config_key`` is
the one reader of dotted keys (``scenario.altitude_m``): ``--set``, sweep files and
``with_overrides`` all go through it.

Units are in the keys and converted once, in the properties below. Every default is the
SPEC's pinned value or today's behaviour; ``configs/default.yaml`` has the same values with the
reasons next to them. The ``daemon`` section and the ``sim`` keys after ``physics_dt_s`` are
read by the MAVLink programs only (``guidance --mavlink``, ``sim-vehicle``); in-process runs
(``guidance mission``, experiments, the planner bench) step the world every
``sim.physics_dt_s``.

Limits: every number has a range no real use comes near, so that a typo (``1e9`` for ``1e3``)
is an error of one line rather than a run that never ends or a result from outside the model:
a run lasts at least one planning step and at most a day of vehicle time
(``MAX_DURATION_S``), an in-process run takes at most ``MAX_PHYSICS_STEPS`` physics steps
(a day at 0.1 s: about three minutes of stepping on one core), speeds stay below 100 m/s,
the origin within the latitudes the flat-earth frame of ``bridge.fields.GeoOrigin`` serves
(85 deg), and the sizes, variances and weights below their ``hi`` bounds.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from guidance.config_fields import Section, field_, key_path, schema
from guidance.power_table import PowerTable, read_power_table
from guidance.yaml_file import ConfigError, read_yaml

MAX_DURATION_S = 86_400.0           # scenario.duration_s: a day of vehicle time
MAX_PHYSICS_STEPS = 1_000_000       # scenario.duration_s / sim.physics_dt_s of in-process runs
MIN_DT_S = 1e-3                     # sim.physics_dt_s and sim.vehicle_dt_s: 1 kHz at most
MAX_SPEED_M_S = 100.0               # the UAV's and the targets' speeds
MAX_ABS_LAT_DEG = 85.0              # origin.lat_deg: bridge.fields.GeoOrigin refuses beyond
MAX_WEIGHT = 1e6                    # planner.lambda1, lambda2, wtp_gamma
MAX_WIND_M_S = 40.0                 # scenario.wind_speed_m_s
MAX_GUST_SIGMA_M_S = 20.0           # scenario.gust_sigma_m_s
DEFAULT_MODE = "lookahead"          # the product's default (README, "Choosing a mode")
# planner.lambda2 of each mode when the configuration says "default" or nothing: paper and
# robust the paper's first ratio 1:0; lookahead 1:400, chosen from configs/lookahead.yaml
DEFAULT_LAMBDA2 = {"paper": 0.0, "robust": 0.0, "lookahead": 400.0}


@dataclass(frozen=True)
class UavConfig(Section):
    SECTION: ClassVar[str] = "uav"
    min_speed_m_s: float = field_(16.0, lo=1.0, hi=MAX_SPEED_M_S)
    max_speed_m_s: float = field_(25.0, lo=1.0, hi=MAX_SPEED_M_S)
    max_bank_deg: float = field_(30.0, lo=0.0, hi=60.0)
    max_accel_m_s2: float = field_(2.0, lo=0.0, lo_open=True, hi=20.0)
    initial_speed_m_s: float = field_(20.0, lo=1.0, hi=MAX_SPEED_M_S)

    @property
    def max_bank_rad(self) -> float:
        return math.radians(self.max_bank_deg)

    def _check_rules(self) -> None:
        if self.max_speed_m_s < self.min_speed_m_s:
            raise ConfigError(
                f"uav.max_speed_m_s: must be >= uav.min_speed_m_s ({self.min_speed_m_s}), "
                f"got {self.max_speed_m_s}")
        if not self.min_speed_m_s <= self.initial_speed_m_s <= self.max_speed_m_s:
            raise ConfigError(
                f"uav.initial_speed_m_s: must be within uav.min_speed_m_s to "
                f"uav.max_speed_m_s ({self.min_speed_m_s} to {self.max_speed_m_s}), "
                f"got {self.initial_speed_m_s}")


@dataclass(frozen=True)
class CameraConfig(Section):
    SECTION: ClassVar[str] = "camera"
    sensor_width_mm: float = field_(5.0, lo=0.0, lo_open=True, hi=100.0)
    sensor_height_mm: float = field_(3.0, lo=0.0, lo_open=True, hi=100.0)
    focal_length_mm: float = field_(5.3, lo=0.0, lo_open=True, hi=1000.0)
    frame_period_s: float = field_(2.0, lo=0.0, lo_open=True, hi=600.0)
    p_detect: float = field_(1.0, lo=0.0, hi=1.0, lo_open=True)
    clutter_per_frame: float = field_(0.0, lo=0.0, hi=50.0)
    range_sigma_frac: float = field_(0.10, lo=0.0, lo_open=True, hi=1.0)
    angle_sigma_rad: float = field_(0.01, lo=0.0, lo_open=True, hi=1.0)
    r_eff_b_m: float = field_(10.0, lo=0.0, lo_open=True, hi=1000.0)


@dataclass(frozen=True)
class ScenarioConfig(Section):
    SECTION: ClassVar[str] = "scenario"
    n_targets: int = field_(1, lo=1, hi=8)
    altitude_m: float = field_(500.0, lo=0.0, lo_open=True, hi=10000.0)
    duration_s: float = field_(400.0, lo=0.0, lo_open=True, hi=MAX_DURATION_S,
                            why="a day of vehicle time")
    target_speed_m_s: float = field_(10.0, lo=0.0, hi=MAX_SPEED_M_S)
    target_spawn_radius_m: float = field_(200.0, lo=0.0, hi=10_000.0)
    heading_spread_deg: float = field_(45.0, lo=0.0, hi=180.0)
    init_pos_sigma_m: float = field_(10.0, lo=0.0, hi=10_000.0)
    init_pos_var_m2: float = field_(100.0, lo=0.0, lo_open=True, hi=1e8)           # sd 10 km
    init_vel_var_m2_s2: float = field_(50.0, lo=0.0, lo_open=True, hi=1e4)         # sd 100 m/s
    # the air mass (guidance.models.wind): a steady wind from a direction (clockwise from
    # north; ``random``: drawn per seed, uniform) and a Gauss-Markov gust of this spread
    wind_speed_m_s: float = field_(0.0, added=True, lo=0.0, hi=MAX_WIND_M_S,
                               why="hurricane force is 33 m/s")
    wind_from_deg: float | str = field_(0.0, added=True, lo=0.0, hi=360.0, choices=("random",))
    gust_sigma_m_s: float = field_(0.0, added=True, lo=0.0, hi=MAX_GUST_SIGMA_M_S)

    @property
    def wind_on(self) -> bool:
        """Any wind or gust: still air (the default) draws nothing and adds nothing."""
        return self.wind_speed_m_s > 0.0 or self.gust_sigma_m_s > 0.0


@dataclass(frozen=True)
class TrackerConfig(Section):
    SECTION: ClassVar[str] = "tracker"
    accel_noise_var_m2_s4: float = field_(0.1, lo=0.0, lo_open=True, hi=100.0)
    gate_prob: float = field_(0.999, lo=0.5, hi=0.999999)
    neg_info_points: int = field_(256, lo=16, hi=4096)
    # lookahead mode: a track whose velocity is unknown (the cue's, a ROI's, a restart's) is
    # a ring of this many Gaussians over its heading (guidance.tracker.ring); 0: one Gaussian.
    # paper and robust never use it (Config.ring_components), so its default is lookahead's
    ring_components: int = field_(8, added=True, lo=0, hi=64)

    def _check_rules(self) -> None:
        if self.ring_components in (1, 2):
            raise ConfigError("tracker.ring_components: must be 0 (no ring) or 3 to 64, got "
                              f"{self.ring_components}")


@dataclass(frozen=True)
class PlannerConfig(Section):
    SECTION: ClassVar[str] = "planner"
    kind: str = field_("nbo", choices=("nbo", "slsqp", "lead_pursuit", "vector_field",
                                    "greedy_worst", "straight_level", "clairvoyant"))
    step_s: float = field_(2.0, lo=0.0, lo_open=True, hi=60.0)
    horizon_steps: int = field_(6, lo=1, hi=20)
    replan_period_s: float = field_(4.0, lo=0.0, lo_open=True)
    lambda1: float = field_(1.0, lo=0.0, hi=MAX_WEIGHT)
    # "default": the mode's ratio (DEFAULT_LAMBDA2), resolved to its number when the Config is
    # built, so a configuration's identity and its rows always hold the number that flew
    lambda2: float | str = field_("default", lo=0.0, hi=MAX_WEIGHT, choices=("default",))
    wtp_gamma: float = field_(250.0, lo=0.0, hi=MAX_WEIGHT)
    pvis_rings: int = field_(4, lo=1, hi=16)
    pvis_per_ring: int = field_(8, lo=3, hi=64)
    seed: int = field_(0, lo=0, hi=2**63 - 1)
    # the plan drifts with the wind the planner is given (the world's steady wind in process,
    # the vehicle's WIND in the daemon); false: the paper's still-air plan in any wind
    wind_aware: bool = field_(True, added=True)
    # lookahead mode: past the horizon the lead-pursuit law flies this many steps more, and
    # the cost counts them (the cost-to-go of a rollout); paper and robust have no tail
    tail_steps: int = field_(8, added=True, lo=1, hi=30)
    tail_step_s: float = field_(4.0, added=True, lo=0.5, hi=30.0)

    def _check_rules(self) -> None:
        ratio = self.replan_period_s / self.step_s
        if not _whole(ratio) or not 1 <= round(ratio) <= self.horizon_steps:
            raise ConfigError(
                "planner.replan_period_s: must be a whole number of planner.step_s "
                f"(1 to horizon_steps steps), got {self.replan_period_s}")


@dataclass(frozen=True)
class SimConfig(Section):
    SECTION: ClassVar[str] = "sim"
    physics_dt_s: float = field_(2.0, lo=MIN_DT_S, why="1 kHz")
    vehicle_dt_s: float = field_(0.02, added=True, lo=MIN_DT_S, hi=0.05,
                             why="1 kHz to 20 Hz")
    loiter_bank_deg: float = field_(20.0, added=True, lo=0.0, hi=60.0)
    battery_low_pct: float = field_(20.0, added=True, lo=0.0, hi=100.0)        # 0: no low level
    battery_critical_pct: float = field_(10.0, added=True, lo=0.0, hi=100.0)   # 0: no failsafe

    def _check_rules(self) -> None:
        if self.battery_low_pct and self.battery_low_pct < self.battery_critical_pct:
            raise ConfigError(
                f"sim.battery_low_pct: must be >= sim.battery_critical_pct "
                f"({self.battery_critical_pct}) or 0, got {self.battery_low_pct}")


@dataclass(frozen=True)
class OriginConfig(Section):
    SECTION: ClassVar[str] = "origin"
    lat_deg: float = field_(39.0, lo=-MAX_ABS_LAT_DEG, hi=MAX_ABS_LAT_DEG,
                        why="where GeoOrigin's flat-earth frame holds")
    lon_deg: float = field_(-84.0, lo=-180.0, hi=180.0)
    alt_amsl_m: float = field_(300.0, lo=-500.0, hi=9000.0)


@dataclass(frozen=True)
class DaemonConfig(Section):
    SECTION: ClassVar[str] = "daemon"
    plan_deadline_s: float = field_(0.5, added=True, lo=0.0, lo_open=True, hi=60.0)
    # the freshness rule (guidance.freshness): vehicle seconds an input may be old and be used
    position_max_age_s: float = field_(1.0, added=True, lo=0.0, lo_open=True, hi=60.0)
    attitude_max_age_s: float = field_(1.0, added=True, lo=0.0, lo_open=True, hi=60.0)
    airspeed_max_age_s: float = field_(1.0, added=True, lo=0.0, lo_open=True, hi=60.0)
    camera_max_age_s: float = field_(6.0, added=True, lo=0.0, lo_open=True, hi=600.0)
    # k of the planner's turn, theta' = theta + k g dt tan(phi) / V: a number fixes it (1: the
    # paper's turn); "fit" plans with the k measured in flight (guidance.turn_fit; 1 until
    # 20 s of turning is seen). The fit is measured and recorded either way.
    turn_rate_factor: float | str = field_(1.0, added=True, lo=0.3, hi=1.5, choices=("fit",))
    # plan with the daemon's own wind triangle where the vehicle sends no WIND (it needs the
    # true airspeed: guidance.wind_estimate); it is recorded either way
    wind_triangle: bool = field_(False, added=True)


@dataclass(frozen=True)
class PublishConfig(Section):
    """What the daemon shows a ground station (``guidance.operator``): the primary track as
    CAMERA_TRACKING_GEO_STATUS and every track as ADSB_VEHICLE (what QGroundControl, MAVProxy
    and Mission Planner draw on their maps); Hz of vehicle time, 0 = not sent."""

    SECTION: ClassVar[str] = "publish"
    enabled: bool = field_(True, added=True)          # false: neither, whatever the rates
    geo_status_hz: float = field_(1.0, added=True, lo=0.0, hi=20.0)
    tracks_hz: float = field_(1.0, added=True, lo=0.0, hi=20.0)
    # PX4 takes ADSB_VEHICLE as air traffic: its traffic check raised "Traffic alert" for each
    # track in SITL (and acts on it if NAV_TRAFF_AVOID says land or return), so the tracks
    # go to a PX4 vehicle only when this says so
    adsb_on_px4: bool = field_(False, added=True)


@dataclass(frozen=True)
class LostConfig(Section):
    """When a track is lost (``guidance.operator.TrackWatch``): no detection for ``after_s``
    vehicle seconds (from the mission's start or its cue if never detected), or, once
    detected, a position sigma (sqrt of the trace) over ``sigma_m``. ``action``, once every
    track is lost: ``search`` (plan on, as ever), ``loiter`` (circle the last estimate until
    a detection), ``rtl`` or ``hand_back`` (the autopilot's RTL, or its own loiter: ArduPlane
    LOITER, PX4 Hold; the daemon stops commanding until the vehicle is put back in its
    control mode or a ROI is set)."""

    SECTION: ClassVar[str] = "lost"
    after_s: float = field_(60.0, added=True, lo=0.0, lo_open=True, hi=MAX_DURATION_S)
    sigma_m: float = field_(200.0, added=True, lo=0.0, lo_open=True, hi=1e5)
    action: str = field_("search", added=True, choices=("search", "loiter", "rtl", "hand_back"))


@dataclass(frozen=True)
class RoiConfig(Section):
    """A ground station's MAV_CMD_DO_SET_ROI_LOCATION (``guidance.operator``): the track it
    sets starts at the ROI with this position sigma and velocity 0 with the scenario's
    ``init_vel_var_m2_s2``."""

    SECTION: ClassVar[str] = "roi"
    sigma_m: float = field_(200.0, added=True, lo=1.0, hi=1e4)


@dataclass(frozen=True)
class FuelConfig(Section):
    """The aircraft's power curve (``guidance.power_table``; ``guidance fit-power`` writes
    one), read and checked with the configuration; a relative path is from the working
    directory. None: the paper's Table I."""

    SECTION: ClassVar[str] = "fuel"
    table: ClassVar[PowerTable | None]           # the file's table, set by the check below
    table_file: str | None = field_(None, added=True)

    def _check_rules(self) -> None:
        try:
            table = None if self.table_file is None else read_power_table(self.table_file)
        except ConfigError as exc:
            raise ConfigError(f"fuel.table_file: {exc}") from None
        object.__setattr__(self, "table", table)      # what the planner and the sim fly


@dataclass(frozen=True)
class Config(Section):
    mode: str = field_(DEFAULT_MODE, choices=("paper", "robust", "lookahead"))
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    uav: UavConfig = field(default_factory=UavConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    tracker: TrackerConfig = field(default_factory=TrackerConfig)
    planner: PlannerConfig = field(default_factory=PlannerConfig)
    sim: SimConfig = field(default_factory=SimConfig)              # the simulated world's steps
    origin: OriginConfig = field(default_factory=OriginConfig)     # of the local NED frame
    daemon: DaemonConfig = field(default_factory=DaemonConfig)     # guidance --mavlink's rules
    fuel: FuelConfig = field(default_factory=FuelConfig)           # the aircraft's power table
    publish: PublishConfig = field(default_factory=PublishConfig)  # the ground station's map
    lost: LostConfig = field(default_factory=LostConfig)           # the lost-target rule
    roi: RoiConfig = field(default_factory=RoiConfig)

    @property
    def expects_detection(self) -> bool:
        """robust and lookahead: the plans expect detection (p_vis) and the tracker takes
        negative information; paper: neither."""
        return self.mode != "paper"

    @property
    def ring_components(self) -> int:
        """Components of a velocity-unknown track's ring: ``tracker.ring_components`` in
        lookahead mode, 0 (one Gaussian) in paper and robust."""
        return self.tracker.ring_components if self.mode == "lookahead" else 0

    def _check_rules(self) -> None:
        """The rules between sections (each section has checked its own keys already)."""
        if self.planner.lambda2 == "default":                 # the mode's ratio, as a number
            object.__setattr__(self, "planner", dataclasses.replace(
                self.planner, lambda2=DEFAULT_LAMBDA2[self.mode]))
        tan_w = self.camera.sensor_width_mm / (2 * self.camera.focal_length_mm)
        if math.radians(self.uav.max_bank_deg) + math.atan(tan_w) >= math.pi / 2:
            raise ConfigError(
                f"uav.max_bank_deg: must leave the camera's edge below the horizon (bank + "
                f"half FOV < 90 deg, so < {90 - math.degrees(math.atan(tan_w)):.1f}), "
                f"got {self.uav.max_bank_deg}")
        for key in ("physics_dt_s", "vehicle_dt_s"):      # in-process runs, then sim-vehicle
            dt = getattr(self.sim, key)
            if not _divides(dt, self.planner.step_s):
                raise ConfigError(
                    f"sim.{key}: must divide planner.step_s ({self.planner.step_s} s) into "
                    f"whole steps, got {dt}")
            if not _divides(dt, self.camera.frame_period_s):
                raise ConfigError(
                    f"camera.frame_period_s: must be a whole multiple of sim.{key} ({dt} s), "
                    f"got {self.camera.frame_period_s}")
        self._check_duration()

    def _check_duration(self) -> None:
        """A run flies at least one planning step, and in-process at most MAX_PHYSICS_STEPS."""
        sc, dt = self.scenario, self.sim.physics_dt_s
        if sc.duration_s < self.planner.step_s:
            raise ConfigError(
                f"scenario.duration_s: must be at least one planning step (planner.step_s, "
                f"{self.planner.step_s} s), got {sc.duration_s}")
        steps = sc.duration_s / dt
        if steps > MAX_PHYSICS_STEPS:
            raise ConfigError(
                f"sim.physics_dt_s: {sc.duration_s:g} s of scenario.duration_s in steps of "
                f"{dt:g} s is {steps:.3g} physics steps; must be at most {MAX_PHYSICS_STEPS} "
                f"(a longer step or a shorter run), got {dt}")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# --------------------------------------------------------------------------- rules

def _whole(ratio: float) -> bool:
    return abs(ratio - round(ratio)) <= 1e-9


def _divides(dt_s: float, period_s: float) -> bool:
    """``period_s`` is a whole number (>= 1) of ``dt_s`` steps."""
    n = period_s / dt_s
    return _whole(n) and round(n) >= 1


# --------------------------------------------------------------------------- the loader

def _build(cls, data: Any, path: str):
    """A section from a mapping: unknown keys refused here, values checked by the section."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{path or 'config'}: must be a mapping, got {data!r}")
    types = {name: tp for name, tp, _ in schema(cls)}
    unknown = sorted(set(data) - set(types), key=str)
    if unknown:
        raise ConfigError(f"{key_path(path, unknown[0])}: unknown key "
                          f"(allowed: {', '.join(types)})")
    return cls(**{name: _build(types[name], value, key_path(path, name))
                  if dataclasses.is_dataclass(types[name]) else value
                  for name, value in data.items()})


def config_from_dict(data: dict | None) -> Config:
    """Build a checked ``Config`` from a plain mapping (missing keys take the defaults)."""
    return _build(Config, data, "")


def load_config(path: str | Path | None, overrides: dict[str, Any] | None = None) -> Config:
    """Read and check a YAML configuration file (None: none, the defaults); every error of the
    file's own starts with its path (``bad.yaml: scenario.altitude_m: must be > 0.0, got
    -5.0``). ``overrides`` (dotted keys) are then written into the file's document
    (``document_with_overrides``), the file read once."""
    doc = read_yaml(path) if path else {}                # its errors name the file already
    try:
        cfg = config_from_dict(doc)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    return document_with_overrides(doc, overrides) if overrides else cfg


# --------------------------------------------------------------------------- dotted keys

def config_key(dotted: Any) -> tuple[str, ...]:
    """The path of one value of ``Config`` named by a dotted key, ``"scenario.altitude_m"`` ->
    ``("scenario", "altitude_m")``. Not a string, an unknown key or a section is a one-line
    ``ConfigError`` that starts with the key and says what is allowed."""
    if not isinstance(dotted, str) or not dotted:
        raise ConfigError(f"{dotted!r}: must be a dotted configuration key like "
                          f"scenario.altitude_m")
    parts = tuple(dotted.split("."))
    cls = Config
    for depth, part in enumerate(parts):
        types = {} if cls is None else {name: tp for name, tp, _ in schema(cls)}
        if part not in types:
            section = ".".join(parts[:depth]) or "the top level"
            allowed = ", ".join(types) or "none (not a section)"
            raise ConfigError(f"{dotted}: unknown configuration key (allowed in {section}: "
                              f"{allowed})")
        cls = types[part] if dataclasses.is_dataclass(types[part]) else None
    if cls is not None:
        raise ConfigError(f"{dotted}: is a section; give one of its keys "
                          f"({', '.join(name for name, _, _ in schema(cls))})")
    return parts


def with_overrides(cfg: Config, overrides: dict[str, Any]) -> Config:
    """A copy of ``cfg`` with dotted keys replaced (``{"scenario.altitude_m": 200}``), checked.
    A new ``mode`` without a new ``planner.lambda2`` takes the new mode's default ratio if the
    ratio was at the old mode's (the paper stays one switch away from the default: ``mode:
    paper`` flies 1:0, not lookahead's 1:400)."""
    data = cfg.to_dict()
    keys = {config_key(dotted) for dotted in overrides}
    if ("mode",) in keys and ("planner", "lambda2") not in keys and \
            cfg.planner.lambda2 == DEFAULT_LAMBDA2[cfg.mode]:
        data["planner"]["lambda2"] = "default"        # a ratio at its mode's default follows
    return document_with_overrides(data, overrides)


def document_with_overrides(doc: dict | None, overrides: dict[str, Any]) -> Config:
    """The Config of a configuration document (a YAML file's or a sweep's ``base``) with dotted
    keys set in the document first: what the document gives stays as given (its
    ``planner.lambda2: 400`` stays 400 whatever ``mode`` an override sets), and what it leaves
    out takes its default in the configuration that results (the ratio, its mode's)."""
    data = copy.deepcopy(doc) if doc else {}
    if not isinstance(data, dict):
        return config_from_dict(data)                    # its one-line error
    for dotted, value in overrides.items():
        *sections, leaf = config_key(dotted)
        node = data
        for depth, section in enumerate(sections):
            if node.get(section) is None:                # absent, or left empty in YAML
                node[section] = {}
            node = node[section]
            if not isinstance(node, dict):
                raise ConfigError(f"{'.'.join(sections[:depth + 1])}: must be a mapping of "
                                  f"keys, got {node!r}")
        node[leaf] = value
    return config_from_dict(data)


def identity_dict(cfg: Config) -> dict[str, Any]:
    """``cfg.to_dict()`` without the keys added after configurations were first stored
    (``field_(added=True)``) while they hold their defaults, and without sections left empty: what
    a configuration's identity hashes, so stored experiments keep theirs when a key is added."""
    def walk(obj) -> dict[str, Any]:
        out = {}
        for name, tp, meta in schema(type(obj)):
            value = getattr(obj, name)
            if dataclasses.is_dataclass(tp):
                sub = walk(value)
                if sub:
                    out[name] = sub
            elif not (meta.get("added") and value == _default(type(obj), name)):
                out[name] = value
        return out
    return walk(cfg)


def _default(cls, name: str) -> Any:
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


# --------------------------------------------------------------------------- ticks

def whole_ticks(period_s: float, dt_s: float, key: str) -> int:
    """``period_s`` in ticks of ``dt_s``; a period that is not a whole multiple is refused."""
    if not _divides(dt_s, period_s):
        raise ConfigError(f"{key}: must be a whole multiple of the {dt_s} s physics step, "
                          f"got {period_s}")
    return int(round(period_s / dt_s))


def frames_per_step(cfg: Config) -> int:
    """Camera frames per planning step: the planner's nominal update counts them (1 when the
    camera is slower than the planner or its period does not divide the step)."""
    dt = cfg.sim.physics_dt_s
    step_ticks = whole_ticks(cfg.planner.step_s, dt, "planner.step_s")
    frame_ticks = whole_ticks(cfg.camera.frame_period_s, dt, "camera.frame_period_s")
    return max(1, step_ticks // frame_ticks) if step_ticks % frame_ticks == 0 else 1
