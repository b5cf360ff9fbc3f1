"""A power table in Table I's form, as a file holds it: pure (no I/O, no numba).

Table I (``guidance.models.fuel``) gives power in W at a row of airspeeds, wings level and at
one bank angle; the model is linear in airspeed between the rows and linear in ``|bank|``
between the two columns. A table file (``fuel.table_file``, written by ``guidance fit-power``)
holds the same thing for the user's own aircraft::

    speed_m_s: [14.0, 20.0, 25.0, 30.0, 35.0]   # at least 2, strictly increasing
    level_w:   [95.0, 105.0, 112.0, 119.0, 130.0]  # wings level, W (>= 0)
    banked_w:  [110.0, 120.0, 135.0, 145.0, 160.0] # at banked_deg, W (>= 0)
    banked_deg: 30.0                             # the second column's bank, (0, 90) deg
    filled: []        # optional: cells that had no data and were filled (fit-power --fill)
    fit: {...}        # optional: how it was fitted (read by no one)

``PowerTable.from_doc`` checks a parsed document and says what is wrong with the key in
front (``speed_m_s: must increase strictly, got [20.0, 14.0]``); ``read_power_table`` reads a
file (``guidance.yaml_file.read_yaml``) and puts its path in front, the configuration puts
``fuel.table_file`` in front of that. ``write_power_table`` writes one that reads back equal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from guidance.yaml_file import ConfigError, read_yaml

MAX_ROWS = 64                        # airspeed rows of a table
MAX_SPEED_M_S = 100.0                # as the configuration's speeds
MAX_POWER_W = 1e6                    # a megawatt: a typo, not an aircraft of ours
KEYS = ("speed_m_s", "level_w", "banked_w", "banked_deg", "filled", "fit")


class PowerTableError(ValueError):
    """A table document of the wrong shape or with values out of range."""


@dataclass(frozen=True)
class PowerTable:
    """Power over airspeed x bank in Table I's form (see the module); ``filled`` names the
    cells that were filled without data (``"level 30 m/s"``)."""

    speed_m_s: tuple[float, ...]
    level_w: tuple[float, ...]
    banked_w: tuple[float, ...]
    banked_deg: float
    filled: tuple[str, ...] = ()

    @classmethod
    def from_doc(cls, doc) -> PowerTable:
        if not isinstance(doc, dict):
            raise PowerTableError(f"must be a mapping with keys {', '.join(KEYS[:4])}, "
                                  f"got {type(doc).__name__}")
        unknown = sorted(set(doc) - set(KEYS), key=str)
        if unknown:
            raise PowerTableError(f"{unknown[0]}: unknown key (allowed: {', '.join(KEYS)})")
        missing = [k for k in KEYS[:4] if k not in doc]
        if missing:
            raise PowerTableError(f"{missing[0]}: missing")
        speed = _numbers("speed_m_s", doc["speed_m_s"])
        if not 2 <= len(speed) <= MAX_ROWS:
            raise PowerTableError(f"speed_m_s: must have 2 to {MAX_ROWS} rows, got {len(speed)}")
        if any(b <= a for a, b in zip(speed, speed[1:], strict=False)):
            raise PowerTableError(f"speed_m_s: must increase strictly, got {list(speed)}")
        if not (0.0 < speed[0] and speed[-1] <= MAX_SPEED_M_S):
            raise PowerTableError(f"speed_m_s: must be within (0, {MAX_SPEED_M_S:g}] m/s, "
                                  f"got {list(speed)}")
        columns = {}
        for key in ("level_w", "banked_w"):
            col = _numbers(key, doc[key])
            if len(col) != len(speed):
                raise PowerTableError(f"{key}: must have one value per speed_m_s row "
                                      f"({len(speed)}), got {len(col)}")
            bad = [p for p in col if not 0.0 <= p <= MAX_POWER_W]
            if bad:
                raise PowerTableError(f"{key}: powers must be within [0, {MAX_POWER_W:g}] W, "
                                      f"got {bad[0]}")
            columns[key] = col
        banked = _numbers("banked_deg", [doc["banked_deg"]])[0]
        if not 0.0 < banked < 90.0:
            raise PowerTableError(f"banked_deg: must be within (0, 90) deg, got {banked}")
        filled = doc.get("filled") or []
        if not isinstance(filled, list) or not all(isinstance(c, str) for c in filled):
            raise PowerTableError(f"filled: must be a list of cell names, got {filled!r}")
        return cls(speed, columns["level_w"], columns["banked_w"], banked, tuple(filled))

    def to_doc(self) -> dict:
        """The document ``from_doc`` reads back to an equal table."""
        return {"speed_m_s": list(self.speed_m_s), "level_w": list(self.level_w),
                "banked_w": list(self.banked_w), "banked_deg": self.banked_deg,
                "filled": list(self.filled)}

    @property
    def banked_rad(self) -> float:
        return math.radians(self.banked_deg)


def read_power_table(path: str | Path) -> PowerTable:
    """The table of a file; a bad one is a one-line ``ConfigError`` naming the file."""
    doc = read_yaml(path)                                  # its errors name the file
    try:
        return PowerTable.from_doc(doc)
    except PowerTableError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def write_power_table(path: str | Path, table: PowerTable, fit: dict | None = None,
                      header: str = "") -> None:
    """Write ``table`` (and ``fit``: how it was made, for the reader) as YAML; ``header``
    lines go first as comments."""
    doc = table.to_doc()
    if fit is not None:
        doc["fit"] = fit
    comments = "".join(f"# {line}\n" for line in header.splitlines())
    Path(path).write_text(comments + yaml.safe_dump(doc, sort_keys=False,
                                                    default_flow_style=None), encoding="utf-8")


def _numbers(key: str, value) -> tuple[float, ...]:
    if not isinstance(value, list):
        raise PowerTableError(f"{key}: must be a list of numbers, got {value!r}")
    out = []
    for x in value:
        if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
            raise PowerTableError(f"{key}: must be finite numbers, got {x!r}")
        out.append(float(x))
    return tuple(out)
