"""The tracker: one Kalman filter per target, JPDA for unlabeled detections (push style).

``Tracker.step(t_s, frame)`` predicts every track to the frame's time and folds the frame in:
JPDA over the gated detections, each track's posterior the moment-matched mixture of its
association hypotheses. The miss hypothesis is the prediction in ``paper`` mode (information
only from detections) and the negative-information posterior in ``robust`` mode (a look that
saw nothing moves the track out of the footprint). A track's detection probability in a frame
is ``P_D`` times the fraction of its position marginal inside the frame's footprint, so a
track far out of view claims no detection and loses nothing by being missed.

In ``robust`` mode with clutter off, a detection outside every track's gate can only be a
target whose track has gone astray (repeated misses can walk a track's velocity away from the
target while the UAV follows it): the most uncertain track that claimed nothing in the frame
restarts at the detection, position covariance the detection's, velocity unknown (0, with the
scenario's initial velocity variance).

Bad frames (NaN or infinite values, a covariance that is not positive definite, time going
backwards) are rejected whole, counted, and leave the state unchanged.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.stats import chi2

from guidance.config import Config
from guidance.models.frame import Frame, frame_problem
from guidance.tracker import kalman
from guidance.tracker.jpda import association_weights
from guidance.tracker.negative_info import (
    condition_on_miss,
    fraction_in_view,
    standard_normal_points,
)
from guidance.tracker.ring import Ring, fold_ring, ring_prior

# Floor of a track's per-frame detection probability: a stale track whose mean has left the
# footprint can still claim a detection in its gate (a recovered target), never impossible.
MIN_TRACK_P_DETECT = 1e-3
# Clutter density used when the configuration says "no clutter" (per m^2): tiny but non-zero,
# so that a detection no track can explain is dropped rather than forced on a track.
NO_CLUTTER_DENSITY = 1e-12
# A miss that the prior says is impossible (all of a P_D = 1 track in view, nothing seen):
# the track is widened by this factor on its covariance and kept at its mean.
SURPRISE_INFLATION = 4.0


@dataclass
class TrackerStats:
    frames: int = 0
    rejected_frames: int = 0            # refused whole (their detections counted below)
    rejected_detections: int = 0
    ungated_detections: int = 0         # in no track's gate
    surprises: int = 0                  # an "impossible" miss: the track widened (see above)
    restarts: int = 0                   # a lost track started again at a detection
    last_rejection: str = ""            # why the last frame was refused
    detections_per_track: list = field(default_factory=list)


class Tracker:
    """Kalman/JPDA tracker for a known number of targets.

    means (n_t, 4), covs (n_t, 4, 4) at ``t0_s``; state is advanced only by ``step``.
    """

    def __init__(self, cfg: Config, means0: np.ndarray, covs0: np.ndarray, t0_s: float):
        self.means = np.array(means0, dtype=float)
        self.covs = np.array(covs0, dtype=float)
        self.t_s = float(t0_s)
        self.accel_var = cfg.tracker.accel_noise_var_m2_s4
        self.gate_d2 = float(chi2.ppf(cfg.tracker.gate_prob, df=2))
        self.p_detect = cfg.camera.p_detect
        self.clutter_per_frame = cfg.camera.clutter_per_frame
        self.negative_info = cfg.expects_detection
        # restart a lost track from an ungated detection: robust (and lookahead), clutter off
        self.restart_ungated = cfg.expects_detection and cfg.camera.clutter_per_frame == 0.0
        self.restart_vel_var = cfg.scenario.init_vel_var_m2_s2
        self.unit_pts = standard_normal_points(cfg.tracker.neg_info_points)
        self.stats = TrackerStats(detections_per_track=[0] * len(self.means))
        # lookahead: a track whose velocity is unknown is a ring of Gaussians (tracker.ring)
        self.ring_components = cfg.ring_components
        self.rings: list[Ring | None] = [self._ring(m, c) for m, c in zip(self.means,
                                                                          self.covs,
                                                                          strict=True)]

    def _ring(self, mean: np.ndarray, cov: np.ndarray) -> Ring | None:
        return ring_prior(mean, cov, self.ring_components) if self.ring_components else None

    @property
    def n_tracks(self) -> int:
        return len(self.means)

    def set_track(self, i: int, mean: np.ndarray, cov: np.ndarray) -> None:
        """Track ``i`` starts anew from (mean, cov) at the tracker's time (a ROI)."""
        self.means[i] = mean
        self.covs[i] = cov
        self.rings[i] = self._ring(self.means[i], self.covs[i])

    def planning_components(self, t_s: float):
        """What the planner searches at ``t_s``: means (n_c, 4), covariances (n_c, 4, 4),
        weights (n_c,) and the track of each (n_c,): one component of weight 1 per ordinary
        track, a ring's heavier components (``Ring.for_planner``) with weights that sum to 1
        per track."""
        means, covs = self.predicted(t_s)
        if not any(r is not None for r in self.rings):
            return means, covs, np.ones(len(means)), np.arange(len(means))
        f, q = kalman.cv_matrices(t_s - self.t_s, self.accel_var)
        out_m, out_c, out_w, out_o = [], [], [], []
        for t, ring in enumerate(self.rings):
            if ring is None:
                out_m.append(means[t:t + 1])
                out_c.append(covs[t:t + 1])
                out_w.append(np.ones(1))
            else:
                r = ring.for_planner().predicted(f, q)
                out_m.append(r.means)
                out_c.append(r.covs)
                out_w.append(r.weights)
            out_o.append(np.full(len(out_w[-1]), t))
        return tuple(np.concatenate(x) for x in (out_m, out_c, out_w, out_o))

    def predicted(self, t_s: float):
        """Track means and covariances predicted to ``t_s`` (the state is not changed)."""
        f, q = kalman.cv_matrices(t_s - self.t_s, self.accel_var)
        means = self.means @ f.T                                   # x- = F x, per track
        covs = f @ self.covs @ f.T + q                             # P- = F P F' + Q
        return means, covs

    def step(self, t_s: float, frame: Frame | None = None) -> bool:
        """Advance to ``t_s`` and fold in ``frame`` (taken at ``t_s``). False if rejected."""
        if frame is not None:
            problem = frame_problem(frame)
            if problem is None and abs(frame.t_s - t_s) > 1e-6:
                problem = f"frame time {frame.t_s} differs from step time {t_s}"
            if problem is not None:
                self._reject(problem, len(np.atleast_1d(frame.positions_ne_m)))
                return False
        if not np.isfinite(t_s) or t_s < self.t_s - 1e-9:
            n_det = 0 if frame is None else len(np.atleast_1d(frame.positions_ne_m))
            self._reject(f"time {t_s} is before the tracker's {self.t_s}", n_det)
            return False
        means, covs = self.predicted(t_s)
        if any(r is not None for r in self.rings):
            f, q = kalman.cv_matrices(t_s - self.t_s, self.accel_var)
            self.rings = [None if r is None else r.predicted(f, q) for r in self.rings]
        self.t_s = float(t_s)
        if frame is None:
            self.means, self.covs = means, covs
            return True
        self.stats.frames += 1
        self.means, self.covs = self._fold(means, covs, frame)
        return True

    def _reject(self, why: str, n_det: int) -> None:
        self.stats.rejected_frames += 1
        self.stats.rejected_detections += n_det
        self.stats.last_rejection = why

    def _fold(self, means, covs, frame: Frame):
        z = np.asarray(frame.positions_ne_m, dtype=float).reshape(-1, 2)
        r = np.asarray(frame.covs_ne_m2, dtype=float).reshape(-1, 2, 2)
        fp = np.asarray(frame.footprint_ne_m, dtype=float)
        n_t, n_d = len(means), len(z)
        # per-track detection probability: P_D times the fraction of the track in view
        pd = np.empty(n_t)
        for t in range(n_t):
            if self.rings[t] is not None:
                continue
            frac, _ = fraction_in_view(means[t], covs[t], self.unit_pts, fp)
            pd[t] = np.clip(self.p_detect * frac, MIN_TRACK_P_DETECT, 1.0 - 1e-9)
        # hypotheses: per (track, detection) a Kalman update, inside the gate
        lik = np.zeros((n_t, n_d))
        gated = np.zeros((n_t, n_d), dtype=bool)
        upd = [[None] * n_d for _ in range(n_t)]
        ring_looks = {}
        for t in range(n_t):
            if self.rings[t] is not None:
                ring_looks[t] = self._ring_looks(self.rings[t], z, r, fp)
                frac, comp_lik, gated[t] = ring_looks[t][:3]
                w = self.rings[t].weights
                pd[t] = np.clip(self.p_detect * float(w @ frac), MIN_TRACK_P_DETECT,
                                1.0 - 1e-9)
                lik[t] = w @ comp_lik
                continue
            for j in range(n_d):
                m_post, c_post, y, s = kalman.update(means[t], covs[t], z[j], r[j])
                if kalman.mahalanobis2(y, s) <= self.gate_d2:
                    gated[t, j] = True
                    lik[t, j] = kalman.gaussian_likelihood(y, s)
                    upd[t][j] = (m_post, c_post)
        self.stats.ungated_detections += int(np.sum(~gated.any(axis=0))) if n_t else n_d
        density = NO_CLUTTER_DENSITY
        if self.clutter_per_frame > 0:
            density = max(self.clutter_per_frame / _quad_area(fp), NO_CLUTTER_DENSITY)
        beta = association_weights(lik, gated, pd, density)
        new_means, new_covs = means.copy(), covs.copy()
        for t in range(n_t):
            if t in ring_looks:
                new_means[t], new_covs[t] = self._fold_ring(t, ring_looks[t], beta[t], fp)
                continue
            comps, weights = [], []
            miss_mean, miss_cov = means[t], covs[t]
            if self.negative_info:
                miss_mean, miss_cov, p_miss = condition_on_miss(
                    means[t], covs[t], self.unit_pts, fp, self.p_detect)
                if p_miss == 0.0 and beta[t, n_d] > 0.5:
                    self.stats.surprises += 1
                    miss_cov = covs[t] * SURPRISE_INFLATION
            comps.append((miss_mean, miss_cov))
            weights.append(beta[t, n_d])
            for j in range(n_d):
                if gated[t, j] and beta[t, j] > 0.0:
                    comps.append(upd[t][j])
                    weights.append(beta[t, j])
            if beta[t, :n_d].sum() > 0.5:
                self.stats.detections_per_track[t] += 1
            new_means[t], new_covs[t] = _moment_match(comps, np.array(weights))
        if self.restart_ungated and n_t:
            claimed = beta[:, :n_d].sum(axis=1) > 0.5
            for j in np.flatnonzero(~gated.any(axis=0)):
                free = [t for t in range(n_t) if not claimed[t]]
                if not free:
                    break
                t = max(free, key=lambda i: covs[i, 0, 0] + covs[i, 1, 1])
                new_means[t] = [z[j, 0], z[j, 1], 0.0, 0.0]       # x = [z, 0]
                new_covs[t] = 0.0
                new_covs[t, :2, :2] = r[j]                        # P = diag(R, sigma_v^2 I)
                new_covs[t, 2, 2] = new_covs[t, 3, 3] = self.restart_vel_var
                self.rings[t] = self._ring(new_means[t], new_covs[t])
                claimed[t] = True
                self.stats.restarts += 1
                self.stats.detections_per_track[t] += 1
        return new_means, new_covs

    def _ring_looks(self, ring: Ring, z: np.ndarray, r: np.ndarray, fp: np.ndarray):
        """A ring track's look at a frame, per component: the fraction in view (K,), the
        likelihood of each detection (K, n_d; 0 outside the component's gate), whether any
        component gates each detection (n_d,), and the updates ``det[k][j]``."""
        n_k, n_d = len(ring.weights), len(z)
        frac = np.empty(n_k)
        lik = np.zeros((n_k, n_d))
        det = [[None] * n_d for _ in range(n_k)]
        for k in range(n_k):
            frac[k], _ = fraction_in_view(ring.means[k], ring.covs[k], self.unit_pts, fp)
            for j in range(n_d):
                m_post, c_post, y, s = kalman.update(ring.means[k], ring.covs[k], z[j], r[j])
                if kalman.mahalanobis2(y, s) <= self.gate_d2:
                    lik[k, j] = kalman.gaussian_likelihood(y, s)
                    det[k][j] = (m_post, c_post)
        return frac, lik, (lik > 0.0).any(axis=0), det

    def _fold_ring(self, t: int, looks, beta_t: np.ndarray, fp: np.ndarray):
        """Track ``t``'s ring after the frame (``ring.fold_ring``); its moments, and the ring
        given up once one component carries the mass."""
        frac, lik, _, det = looks
        ring = self.rings[t]
        miss = []
        for k in range(len(ring.weights)):
            m, c = ring.means[k], ring.covs[k]
            if self.negative_info:
                m, c, _ = condition_on_miss(m, c, self.unit_pts, fp, self.p_detect)
            miss.append((m, c))
        if np.all(self.p_detect * frac >= 1.0) and beta_t[-1] > 0.5:
            self.stats.surprises += 1                  # every component was wholly in view
            miss = [(m, c * SURPRISE_INFLATION) for m, c in miss]
        if beta_t[:-1].sum() > 0.5:
            self.stats.detections_per_track[t] += 1
        ring = fold_ring(ring, miss, det, frac, lik, beta_t, self.p_detect)
        self.rings[t] = None if ring.collapsed() else ring
        return ring.moments()


def _moment_match(comps, weights: np.ndarray):
    """Mean and covariance of a Gaussian mixture (weights sum to 1 after normalising)."""
    weights = weights / weights.sum()
    mean = sum(w * m for w, (m, _) in zip(weights, comps, strict=True))
    cov = np.zeros((4, 4))
    for w, (m, c) in zip(weights, comps, strict=True):
        d = m - mean
        cov += w * (c + np.outer(d, d))              # P = sum_j beta_j (P_j + d_j d_j')
    return mean, 0.5 * (cov + cov.T)


def _quad_area(corners: np.ndarray) -> float:
    x, y = corners[:, 0], corners[:, 1]
    nxt = [1, 2, 3, 0]
    return float(0.5 * abs(np.dot(x, y[nxt]) - np.dot(y, x[nxt])))      # shoelace
