"""The clairvoyant's "tracker": the true target states, and the covariance a tracker would
have if it always knew which detection is which (issue 12's physical limit).

``planner.kind: clairvoyant`` plans with NBO of the configured mode on this belief: the
means are the world's true target states (a callable gives them), the covariances are
predicted every frame (``P = F P F' + Q``) and updated with each detection's own
measurement covariance for the true target nearest to it (``P = (P^-1 + H' R^-1 H)^-1``).
In-process runs only (``guidance.mission``): nothing in flight knows the truth. Its
estimates are the truth, so its error is 0 by construction; what it bounds is what a
planner can see (observed, ever seen, lost at the end) with the same dynamics, camera and
horizon.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from guidance.config import Config
from guidance.tracker import kalman
from guidance.tracker.tracker import Frame, TrackerStats


class TruthTracker:
    """The ``Tracker`` interface the controller uses, on the truth."""

    def __init__(self, cfg: Config, truth: Callable[[], np.ndarray], covs0: np.ndarray,
                 t0_s: float):
        self.truth = truth
        self.covs = np.array(covs0, dtype=float)
        self.t_s = float(t0_s)
        self.accel_var = cfg.tracker.accel_noise_var_m2_s4
        self.rings = [None] * len(self.covs)
        self.stats = TrackerStats(detections_per_track=[0] * len(self.covs))

    @property
    def n_tracks(self) -> int:
        return len(self.covs)

    @property
    def means(self) -> np.ndarray:
        return np.array(self.truth(), dtype=float)

    def predicted(self, t_s: float):
        f, q = kalman.cv_matrices(t_s - self.t_s, self.accel_var)
        return self.means, f @ self.covs @ f.T + q

    def planning_components(self, t_s: float):
        means, covs = self.predicted(t_s)
        return means, covs, np.ones(len(means)), np.arange(len(means))

    def step(self, t_s: float, frame: Frame | None = None) -> bool:
        _, self.covs = self.predicted(t_s)
        self.t_s = float(t_s)
        if frame is None:
            return True
        self.stats.frames += 1
        z = np.asarray(frame.positions_ne_m, dtype=float).reshape(-1, 2)
        r = np.asarray(frame.covs_ne_m2, dtype=float).reshape(-1, 2, 2)
        pos = self.means[:, :2]
        for j in range(len(z)):
            t = int(np.argmin(np.hypot(*(pos - z[j]).T)))   # the true target it came from
            info = np.linalg.inv(self.covs[t])
            info[:2, :2] += np.linalg.inv(r[j])
            self.covs[t] = np.linalg.inv(info)
            self.covs[t] = 0.5 * (self.covs[t] + self.covs[t].T)
            self.stats.detections_per_track[t] += 1
        return True
