"""Sweep files: a base configuration, axes of values, and the configurations they expand to.

A sweep file is YAML with these keys (every one but ``base`` optional, at least one of
``axes``, ``grids`` and ``extra`` required)::

    name: paper                    # a label for the report (default: the file's stem)
    description: ...               # free text, shown in the report
    runs: 500                      # runs per configuration, at most 1,000,000 (``--runs``
                                   # overrides)
    base:                          # Config keys, nested as in configs/default.yaml
      mode: paper
    axes:                          # dotted Config keys -> lists of values; crossed with
      scenario.altitude_m: [200, 500, 1000]      # every grid below (or alone)
    grids:                         # several products, each crossed with ``axes``
      - {scenario.n_targets: [1], planner.lambda2: [0, 1, 5, 10, 15, 20]}
      - {scenario.n_targets: [2], planner.lambda2: [0, 1, 5, 10, 15]}
    extra:                         # explicit configurations: dotted overrides of ``base``
      - {planner.kind: slsqp, scenario.altitude_m: 500}

Each configuration is the ``base`` document with its dotted values written in, then built
(``guidance.config.document_with_overrides``): a key the base gives stays unless the
configuration sets it, and one neither gives takes its default in the configuration that
results (``planner.lambda2``: the mode's ratio, so ``mode: [robust, lookahead]`` flies 1:0 and
1:400).

The configurations are, in order: for each grid (or once, with no grids) the product of
``axes`` and the grid's axes, the file's order with the last axis varying fastest; then each
``extra`` entry. Checked strictly: an unknown key, an empty list, a key in both ``axes`` and a
grid, a value the Config rejects, two entries resolving to the same configuration: one line
naming it (``ExperimentError``).

A configuration's identity is the hash of its full resolved configuration
(``guidance.config.identity_dict``: ``Config.to_dict()`` less the keys added since, while they
hold their defaults), so any change of any key (a default included) gives a new identity and
never reuses another's rows, and adding a key leaves stored identities as they were.
"""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from guidance.argtypes import MAX_RUNS
from guidance.config import (
    Config,
    ConfigError,
    config_from_dict,
    config_key,
    document_with_overrides,
    identity_dict,
    read_yaml,
)

DEFAULT_RUNS = 500                    # paper VII: 500 Monte Carlo runs per configuration
MAX_CONFIGS = 100_000
TOP_KEYS = ("name", "description", "runs", "base", "axes", "grids", "extra")


class ExperimentError(ValueError):
    """Bad sweep input, database or cluster: reported as one line, exit non-zero."""


def config_hash(cfg: Config) -> str:
    """Identity of a configuration: SHA-256 of its canonical JSON, first 16 hex digits."""
    text = json.dumps(identity_dict(cfg), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepConfig:
    """One configuration of a sweep: its Config, its identity and the values that made it."""

    cfg: Config
    hash: str
    overrides: dict = field(default_factory=dict)

    @property
    def label(self) -> str:
        return describe(self.cfg)


@dataclass(frozen=True)
class Sweep:
    name: str
    path: str
    runs: int
    configs: tuple
    description: str = ""

    @property
    def n_runs(self) -> int:
        return self.runs * len(self.configs)


def describe(cfg: Config) -> str:
    """Short human label: ``paper nbo 1 target 200 m 1:20`` (``... ring 8``: lookahead's
    acquisition ring, ``tracker.ring_components``)."""
    sc, pl = cfg.scenario, cfg.planner
    tgt = f"{sc.n_targets} target" + ("s" if sc.n_targets > 1 else "")
    ring = f" ring {cfg.ring_components}" if cfg.ring_components else ""
    return (f"{cfg.mode} {pl.kind} {tgt} {sc.altitude_m:g} m "
            f"{pl.lambda1:g}:{pl.lambda2:g}{ring}")


def _check_key(where: str, dotted: Any) -> str:
    """``dotted`` names one value of the Config, or an error naming ``where.dotted``."""
    try:
        config_key(dotted)
    except ConfigError as exc:
        raise ExperimentError(f"{where}.{exc}") from None
    return dotted


def _check_axes(where: str, axes: Any) -> dict[str, list]:
    if not isinstance(axes, dict):
        raise ExperimentError(f"{where}: must be a mapping of dotted keys to lists of values, "
                              f"got {axes!r}")
    if not axes:
        raise ExperimentError(f"{where}: empty (no axes): the grid has no configurations")
    out = {}
    for key, values in axes.items():
        _check_key(where, key)
        if not isinstance(values, list):
            raise ExperimentError(f"{where}.{key}: must be a list of values, got {values!r}")
        if not values:
            raise ExperimentError(f"{where}.{key}: empty list: the grid has no configurations")
        if any(isinstance(v, (dict, list)) for v in values):
            raise ExperimentError(f"{where}.{key}: values must be scalars, got {values!r}")
        seen = set()
        for v in values:
            ident = json.dumps(v)
            if ident in seen:
                raise ExperimentError(f"{where}.{key}: value {v!r} listed twice")
            seen.add(ident)
        out[key] = values
    return out


def _product(axes: dict[str, list]) -> list[dict]:
    keys = list(axes)
    combos = itertools.product(*(axes[k] for k in keys))
    return [dict(zip(keys, combo, strict=True)) for combo in combos]


def sweep_from_dict(doc: Any, path: str = "<sweep>", name: str | None = None) -> Sweep:
    """Expand a parsed sweep document into its configurations (checked); every error is one
    line starting with ``path``."""
    try:
        return _expand(doc, str(path), name)
    except ExperimentError as exc:
        raise ExperimentError(f"{path}: {exc}") from None


def _expand(doc: Any, path: str, name: str | None) -> Sweep:
    if not isinstance(doc, dict):
        raise ExperimentError(f"a sweep file must be a mapping with keys "
                              f"{', '.join(TOP_KEYS)}")
    unknown = sorted(set(doc) - set(TOP_KEYS), key=str)
    if unknown:
        raise ExperimentError(f"{unknown[0]}: unknown key (allowed: "
                              f"{', '.join(TOP_KEYS)})")
    runs = doc.get("runs", DEFAULT_RUNS)
    if isinstance(runs, bool) or not isinstance(runs, int) or not 1 <= runs <= MAX_RUNS:
        raise ExperimentError(f"runs: must be an integer >= 1 and <= {MAX_RUNS}, got {runs!r}")
    base_doc = doc.get("base") or {}
    try:
        base = config_from_dict(base_doc)
    except ConfigError as exc:
        raise ExperimentError(f"base.{exc}") from None

    axes = _check_axes("axes", doc["axes"]) if "axes" in doc else {}
    grids_doc = doc.get("grids")
    if grids_doc is not None and (not isinstance(grids_doc, list) or not grids_doc):
        raise ExperimentError(f"grids: must be a non-empty list of axis mappings, "
                              f"got {grids_doc!r}")
    extra_doc = doc.get("extra")
    if extra_doc is not None and (not isinstance(extra_doc, list) or not extra_doc):
        raise ExperimentError(f"extra: must be a non-empty list of mappings of "
                              f"dotted keys to values, got {extra_doc!r}")
    if not axes and grids_doc is None and extra_doc is None:
        raise ExperimentError("empty grid: give axes, grids or extra "
                              "(one configuration: extra: [{}])")

    entries: list[tuple[str, dict]] = []             # (where, dotted overrides)
    grids = grids_doc if grids_doc is not None else ([None] if axes else [])
    for gi, grid in enumerate(grids):
        if grid is None:
            combos, where = _product(axes), "axes"
        else:
            where = f"grids[{gi}]"
            g = _check_axes(where, grid)
            both = sorted(set(g) & set(axes))
            if both:
                raise ExperimentError(f"{where}.{both[0]}: also in axes; give it in "
                                      f"one place")
            combos = _product({**axes, **g})
        entries.extend((where, c) for c in combos)
        if len(entries) > MAX_CONFIGS:
            raise ExperimentError(f"more than {MAX_CONFIGS} configurations")
    for ei, item in enumerate(extra_doc or []):
        where = f"extra[{ei}]"
        if not isinstance(item, dict):
            raise ExperimentError(f"{where}: must be a mapping of dotted keys to "
                                  f"values, got {item!r}")
        for key, value in item.items():
            _check_key(where, key)
            if isinstance(value, (dict, list)):
                raise ExperimentError(f"{where}.{key}: must be a scalar, got {value!r}")
        entries.append((where, dict(item)))

    configs, seen = [], {}
    for where, overrides in entries:
        try:
            cfg = document_with_overrides(base_doc, overrides) if overrides else base
        except ConfigError as exc:
            raise ExperimentError(f"{where}: {exc}") from None
        h = config_hash(cfg)
        if h in seen:
            raise ExperimentError(f"{where} {_fmt(overrides)}: the same configuration "
                                  f"as {seen[h]}")
        seen[h] = f"{where} {_fmt(overrides)}"
        configs.append(SweepConfig(cfg, h, overrides))
    if not configs:
        raise ExperimentError("empty grid: no configurations")
    label = name or doc.get("name") or Path(path).stem
    if not isinstance(label, str):
        raise ExperimentError(f"name: must be a string, got {label!r}")
    desc = doc.get("description", "")
    if not isinstance(desc, str):
        raise ExperimentError(f"description: must be a string, got {desc!r}")
    return Sweep(label, str(path), runs, tuple(configs), desc.strip())


def _fmt(overrides: dict) -> str:
    return "{" + ", ".join(f"{k}: {v}" for k, v in overrides.items()) + "}"


def load_sweep(path: str | Path) -> Sweep:
    """Read and expand a sweep file; any problem is one ``ExperimentError`` line."""
    try:
        doc = read_yaml(path)
    except ConfigError as exc:
        raise ExperimentError(str(exc)) from None
    return sweep_from_dict(doc, str(path))


__all__ = ["DEFAULT_RUNS", "ExperimentError", "Sweep", "SweepConfig", "config_hash",
           "describe", "load_sweep", "sweep_from_dict"]
