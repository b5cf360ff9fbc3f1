"""Negative information: "looked and saw nothing" (SPEC, "Two modes", robust item 2).

A frame in which a track got no detection multiplies its prior by the probability of that,
``1 - P_D * 1[x in footprint]``, and the track moves to the moment-matched Gaussian of the
result. The position marginal is integrated on fixed quasi-random points (scrambled Sobol,
fixed seed, through the normal inverse CDF and the Cholesky factor of the position
covariance); the velocity is conditioned linearly on the position
(``v | p ~ N(mu_v + G (p - mu_p), P_vv - G P_pv)``, ``G = P_vp P_pp^-1``), which gives the
full 4-D moments in closed form from the position moments.
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri
from scipy.stats import qmc

from guidance.models.camera import points_in_quad

_POINT_SEED = 20240611


def standard_normal_points(n: int) -> np.ndarray:
    """Fixed quasi-random standard-normal points (n, 2): same ``n``, same points, always."""
    m = int(np.ceil(np.log2(n)))
    u = qmc.Sobol(d=2, scramble=True, seed=_POINT_SEED).random_base2(m)[:n]
    z = ndtri(np.clip(u, 1e-12, 1 - 1e-12))
    # recentre and whiten so the points reproduce mean 0 and covariance I exactly: a prior
    # that the footprint does not touch then comes back unchanged, not distorted by the set
    z = z - z.mean(axis=0)
    chol = np.linalg.cholesky(z.T @ z / n)
    return z @ np.linalg.inv(chol).T


def position_points(mean: np.ndarray, cov: np.ndarray, unit_pts: np.ndarray) -> np.ndarray:
    """Points (m, 2) of N(mean[:2], cov[:2, :2]) from standard-normal ``unit_pts`` (m, 2)."""
    chol = np.linalg.cholesky(cov[:2, :2] + 1e-9 * np.eye(2))
    return mean[:2] + unit_pts @ chol.T


def fraction_in_view(mean, cov, unit_pts, footprint_ne_m) -> tuple[float, np.ndarray]:
    """Fraction of the position marginal inside the footprint quad, and the inside mask."""
    pts = position_points(mean, cov, unit_pts)
    inside = points_in_quad(pts, footprint_ne_m)
    return float(inside.mean()), inside


def condition_on_miss(mean: np.ndarray, cov: np.ndarray, unit_pts: np.ndarray,
                      footprint_ne_m: np.ndarray, p_detect: float):
    """Moment-matched posterior of N(mean, cov) after a look that saw nothing.

    Returns ``(mean+, cov+, p_miss)`` with ``p_miss = 1 - P_D * P(in view)`` the probability
    of the miss under the prior. When (numerically) every point is in view and P_D = 1, the
    miss contradicts the prior: the prior is returned unchanged with ``p_miss = 0`` and the
    caller decides (the tracker widens the track, see ``Tracker``).
    """
    pts = position_points(mean, cov, unit_pts)
    inside = points_in_quad(pts, footprint_ne_m)
    if not inside.any():
        return mean.copy(), cov.copy(), 1.0            # nothing of the track was in view
    w = 1.0 - p_detect * inside.astype(float)         # likelihood of "no detection"
    w_sum = w.sum()
    p_miss = w_sum / len(w)
    if w_sum <= 1e-9:
        return mean.copy(), cov.copy(), 0.0
    w = w / w_sum
    mu_p = w @ pts                                     # E[p | miss]
    dp = pts - mu_p
    c_pp = (w[:, None] * dp).T @ dp                    # Cov[p | miss]
    p_pp, p_pv, p_vv = cov[:2, :2], cov[:2, 2:], cov[2:, 2:]
    g = np.linalg.solve(p_pp, p_pv).T                  # G = P_vp P_pp^-1
    mean_post = np.empty(4)
    mean_post[:2] = mu_p
    mean_post[2:] = mean[2:] + g @ (mu_p - mean[:2])   # E[v] = mu_v + G (E[p] - mu_p)
    cov_post = np.empty((4, 4))
    cov_post[:2, :2] = c_pp
    cov_post[:2, 2:] = c_pp @ g.T                      # Cov[p, v] = C_pp G'
    cov_post[2:, :2] = cov_post[:2, 2:].T
    cov_post[2:, 2:] = p_vv - g @ p_pv + g @ c_pp @ g.T
    return mean_post, 0.5 * (cov_post + cov_post.T), float(p_miss)
