"""What a planner returns."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PlanResult:
    """A plan: controls (H, 2) = [(accel_m_s2, bank_rad)], its cost (eq. 6), the UAV's
    nominal trajectory (H + 1, 4) = (north_m, east_m, speed_m_s, heading_rad), the nominal
    traces (H, n_t), and how many candidate sequences were evaluated."""

    success: bool
    cost: float
    controls: np.ndarray
    trajectory: np.ndarray
    traces: np.ndarray
    n_evals: int
    message: str = ""


def shift_plan(controls: np.ndarray, steps: int) -> np.ndarray:
    """A warm start: the previous plan advanced by ``steps``, its last control repeated."""
    if steps <= 0:
        return controls.copy()
    tail = np.repeat(controls[-1:], steps, axis=0)
    return np.vstack([controls[steps:], tail])[: len(controls)]
