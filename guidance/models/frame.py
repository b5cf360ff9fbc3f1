"""One camera frame: what the simulator and the bridge make and the tracker takes.

A plain value with no behaviour of its own, here at the bottom so that ``sim_vehicle`` (which
makes frames), ``bridge.detections`` (which carries them over MAVLink) and ``guidance.tracker``
(which folds them in) share it without importing one another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One processed camera frame: unlabeled detections and the footprint that was looked at.

    positions_ne_m (n, 2), covs_ne_m2 (n, 2, 2), footprint_ne_m (4, 2) corners of the convex
    ground footprint. ``n`` may be 0: a look that saw nothing.
    """

    t_s: float
    positions_ne_m: np.ndarray
    covs_ne_m2: np.ndarray
    footprint_ne_m: np.ndarray


def frame_problem(frame: Frame) -> str | None:
    """Why a frame is unusable, or None."""
    pos = np.asarray(frame.positions_ne_m, dtype=float)
    covs = np.asarray(frame.covs_ne_m2, dtype=float)
    fp = np.asarray(frame.footprint_ne_m, dtype=float)
    if not np.isfinite(frame.t_s):
        return "time is not finite"
    if pos.ndim != 2 or pos.shape[1] != 2 or covs.shape != (pos.shape[0], 2, 2):
        return (f"detections must be (n, 2) with covariances (n, 2, 2), "
                f"got {pos.shape}, {covs.shape}")
    if fp.shape != (4, 2):
        return f"footprint must be (4, 2), got {fp.shape}"
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(covs)) and np.all(np.isfinite(fp))):
        return "a detection or the footprint has NaN or infinite values"
    for c in covs:
        if abs(c[0, 1] - c[1, 0]) > 1e-6 * (abs(c[0, 0]) + abs(c[1, 1])) or c[0, 0] <= 0 \
                or c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0] <= 0:
            return "a detection covariance is not symmetric positive definite"
    return None
