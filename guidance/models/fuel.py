"""Fuel (battery power) model from the paper's Table I.

Table I gives power (labelled Watt-hr in the paper, used as W: 95 W for an hour is 95 Wh)
at five speeds, wings level and at a 30 deg bank. We interpolate linearly in speed between the
rows (extrapolating linearly past the end rows) and linearly in ``|bank|`` between the two
columns. Energy over a run is ``sum P dt / 3600`` Wh: 400 s wings level at 14 m/s is 10.56 Wh.

The planner's fuel term ``B`` is the *mean power over the horizon in W* (SPEC, "Cost"); that
unit choice lives in ``guidance.planner.cost`` and nowhere else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit

TABLE_SPEED_M_S = (14.0, 20.0, 25.0, 30.0, 35.0)
TABLE_LEVEL_W = (95.0, 105.0, 112.0, 119.0, 130.0)
TABLE_BANK30_W = (110.0, 120.0, 135.0, 145.0, 160.0)


@dataclass(frozen=True)
class FuelTable:
    """Table I as arrays, with the bank angle of its second column."""

    speed_m_s: np.ndarray
    level_w: np.ndarray
    banked_w: np.ndarray
    banked_rad: float

    @classmethod
    def paper(cls) -> FuelTable:
        return cls(np.array(TABLE_SPEED_M_S), np.array(TABLE_LEVEL_W),
                   np.array(TABLE_BANK30_W), math.radians(30.0))

    @classmethod
    def of(cls, table) -> FuelTable:
        """The arrays of a table in Table I's form (``guidance.power_table.PowerTable``, as
        ``fuel.table_file`` gives one); None: the paper's Table I."""
        if table is None:
            return cls.paper()
        return cls(np.array(table.speed_m_s), np.array(table.level_w),
                   np.array(table.banked_w), math.radians(table.banked_deg))

    def power_w(self, speed_m_s: float, bank_rad: float) -> float:
        return power_w(speed_m_s, abs(bank_rad), self.speed_m_s, self.level_w, self.banked_w,
                       self.banked_rad)


@njit(cache=True)
def power_w(speed_m_s, abs_bank_rad, table_speed, table_level, table_banked, banked_rad):
    """Power in W at ``speed_m_s`` and ``|bank|``: bilinear in (V, |phi|) over Table I."""
    n = table_speed.shape[0]
    i = 0
    while i < n - 2 and speed_m_s > table_speed[i + 1]:
        i += 1
    w = (speed_m_s - table_speed[i]) / (table_speed[i + 1] - table_speed[i])
    level = table_level[i] + w * (table_level[i + 1] - table_level[i])
    banked = table_banked[i] + w * (table_banked[i + 1] - table_banked[i])
    return level + (abs_bank_rad / banked_rad) * (banked - level)


def energy_wh(power_w_samples: np.ndarray, dt_s: float) -> float:
    """Energy in Wh of power samples (n,) held for ``dt_s`` each: ``sum P dt / 3600``."""
    return float(np.sum(power_w_samples) * dt_s / 3600.0)
