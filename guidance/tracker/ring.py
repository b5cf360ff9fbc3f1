"""The ring: a track whose velocity is unknown, as a Gaussian mixture over its heading.

A cue gives a target's position and says nothing of where it is going: velocity 0 with a
wide isotropic variance (SPEC: 50 m^2/s^2 per axis). One Gaussian puts the target, seconds
later, in a disc centred on where it was; a target that moves at its speed is on a ring that
grows about that point, and a disc spends most of its mass where the target is not. The
ring holds ``K`` components, each the prior's position with one heading's velocity:

    v_k = mu_v + a L (cos th_k, sin th_k),  th_k = 2 pi k / K,

``L`` the Cholesky factor of the prior's velocity covariance. A component's velocity
covariance is ``L C_k L'``, ``C_k`` in the whitened frame long across the heading (a sector
of width ``2 pi / K``: variance ``a^2 (2 pi / K)^2 / 12``, a uniform arc's) and short along
it (speed sigma ``RADIAL_FRAC`` a: targets move at about one speed, as the paper's do); ``a``
is chosen so that the mixture has the prior's mean and covariance exactly. The ring is the
same first two moments, shaped as a moving target's.

A frame updates every component as the tracker updates a Gaussian track: the miss through
negative information, each gated detection through the Kalman update, the weights through
the likelihoods; JPDA sees the track as the mixture (its detection probability and its
likelihoods the weighted sums of the components'). Once one component carries
``COLLAPSE_WEIGHT`` of the mass the track becomes the mixture's moment-matched Gaussian and an
ordinary track from then on; so too once the components agree (every mean within one sigma
of the mixture's: detections have pulled them together). Components below ``PRUNE_WEIGHT``
are dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

COLLAPSE_WEIGHT = 0.99       # one component this heavy: the track is one Gaussian again
RADIAL_FRAC = 0.1            # a component's speed sigma, as a fraction of the ring's speed
PRUNE_WEIGHT = 1e-4          # a component this light is dropped (weights renormalised)
AGREE_D2 = 1.0               # ... or every component this close to the mixture's mean
EIG_FLOOR = 1e-6             # a component's covariance eigenvalues, at least this of the largest
PLAN_WEIGHT = 0.02           # the planner is given the components this heavy (renormalised)


@dataclass
class Ring:
    """weights (K,) summing to 1, means (K, 4), covs (K, 4, 4), one track's mixture."""

    weights: np.ndarray
    means: np.ndarray
    covs: np.ndarray

    def moments(self) -> tuple[np.ndarray, np.ndarray]:
        """The mixture's mean (4,) and covariance (4, 4)."""
        return mixture_moments(self.weights, self.means, self.covs)

    def predicted(self, f: np.ndarray, q: np.ndarray) -> Ring:
        """Every component through x = F x, P = F P F' + Q."""
        return Ring(self.weights.copy(), self.means @ f.T, f @ self.covs @ f.T + q)

    def collapsed(self) -> bool:
        """One component carries the mass, or the components agree: every mean within one
        sigma (its own covariance's Mahalanobis distance) of the mixture's."""
        if len(self.weights) == 1 or float(self.weights.max()) >= COLLAPSE_WEIGHT:
            return True
        mean, _ = self.moments()
        d = self.means - mean
        d2 = np.einsum("ka,kab,kb->k", d, np.linalg.inv(self.covs), d)
        return bool(np.all(d2 <= AGREE_D2))

    def pruned(self) -> Ring:
        keep = self.weights >= PRUNE_WEIGHT
        w = self.weights[keep]
        return Ring(w / w.sum(), self.means[keep], self.covs[keep])

    def for_planner(self) -> Ring:
        """The components the planner searches: those of at least ``PLAN_WEIGHT``."""
        keep = self.weights >= min(PLAN_WEIGHT, float(self.weights.max()))
        w = self.weights[keep]
        return Ring(w / w.sum(), self.means[keep], self.covs[keep])


def ring_prior(mean: np.ndarray, cov: np.ndarray, k: int) -> Ring | None:
    """The ring of ``k`` components with the moments of N(mean, cov); None where the prior
    is not a velocity-unknown one (position and velocity correlated) or ``k`` < 3."""
    mean, cov = np.asarray(mean, float), np.asarray(cov, float)
    if k < 3 or np.any(np.abs(cov[:2, 2:]) > 1e-9 * (1.0 + np.abs(cov).max())):
        return None
    sector = 2.0 * math.pi / k
    tangential = sector * sector / 12.0                  # per a^2: a sector's arc
    a2 = 2.0 / (1.0 + tangential + RADIAL_FRAC ** 2)     # sum_k w (d d' + C_k) = P_vv
    chol = np.linalg.cholesky(cov[2:, 2:])
    th = sector * np.arange(k)
    radial = np.column_stack([np.cos(th), np.sin(th)])   # whitened unit vectors
    across = np.column_stack([-np.sin(th), np.cos(th)])
    means = np.tile(mean, (k, 1))
    means[:, 2:] += math.sqrt(a2) * radial @ chol.T
    white = a2 * (tangential * np.einsum("ka,kb->kab", across, across)
                  + RADIAL_FRAC ** 2 * np.einsum("ka,kb->kab", radial, radial))
    covs = np.tile(cov, (k, 1, 1))
    covs[:, 2:, 2:] = chol @ white @ chol.T
    return Ring(np.full(k, 1.0 / k), means, covs)


def mixture_moments(weights: np.ndarray, means: np.ndarray, covs: np.ndarray):
    """Mean and covariance of sum_k w_k N(m_k, P_k) (the weights normalised here)."""
    w = weights / weights.sum()
    mean = w @ means
    d = means - mean
    cov = np.einsum("k,kab->ab", w, covs) + (w[:, None] * d).T @ d
    return mean, 0.5 * (cov + cov.T)


def fold_ring(ring: Ring, miss: list, det: list, p_in_view: np.ndarray, lik: np.ndarray,
              beta: np.ndarray, p_detect: float) -> Ring:
    """The ring after a frame, given JPDA's track-level association weights.

    miss[k] = (mean, cov) of component k after the miss (negative information or the
    prediction); det[k][j] = (mean, cov) after detection j or None outside k's gate;
    p_in_view (K,) the fraction of component k in view; lik (K, n_d) component k's
    likelihood of detection j (0 outside its gate); beta (n_d + 1,) the track's JPDA
    weights, the last the miss. Hypothesis h splits its weight over the components as
    their prior weight times their likelihood of h; each component is then the moment match
    of its pieces.
    """
    w0 = ring.weights
    n_k, n_d = lik.shape
    pieces = [[] for _ in range(n_k)]
    p_miss = w0 * (1.0 - p_detect * p_in_view)
    if p_miss.sum() > 0.0:
        share = beta[n_d] * p_miss / p_miss.sum()
    else:                                  # a miss every component says is impossible
        share = beta[n_d] * w0
    for k in range(n_k):
        pieces[k].append((share[k], *miss[k]))
    for j in range(n_d):
        p_det = w0 * lik[:, j]
        if beta[j] <= 0.0 or p_det.sum() <= 0.0:
            continue
        share = beta[j] * p_det / p_det.sum()
        for k in range(n_k):
            if share[k] > 0.0:
                pieces[k].append((share[k], *det[k][j]))
    weights = np.array([sum(p[0] for p in pc) for pc in pieces])
    means, covs = np.empty((n_k, 4)), np.empty((n_k, 4, 4))
    for k, pc in enumerate(pieces):
        wk = np.array([p[0] for p in pc])
        if wk.sum() <= 0.0:
            means[k], covs[k] = pc[0][1], pc[0][2]
            continue
        means[k], covs[k] = mixture_moments(wk, np.array([p[1] for p in pc]),
                                            np.array([p[2] for p in pc]))
    if weights.sum() <= 0.0:
        weights = w0.copy()
    return Ring(weights / weights.sum(), means, _floored(covs)).pruned()


def _floored(covs: np.ndarray) -> np.ndarray:
    """Covariances (K, 4, 4) made positive definite: eigenvalues floored at ``EIG_FLOOR`` of
    the largest. A component almost wholly in view that saw nothing keeps the few quadrature
    points outside the footprint, whose spread can be of rank one; the true posterior is not."""
    vals, vecs = np.linalg.eigh(0.5 * (covs + np.swapaxes(covs, 1, 2)))
    vals = np.maximum(vals, EIG_FLOOR * np.maximum(vals.max(axis=1, keepdims=True), 1.0))
    return np.einsum("kab,kb,kcb->kac", vecs, vals, vecs)
