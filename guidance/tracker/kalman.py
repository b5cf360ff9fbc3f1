"""Kalman filter predict/update for the constant-velocity track state [x, y, vx, vy].

The equations are filterpy's (``filterpy.kalman.predict`` / ``update``), written out for a
2-D position measurement with its own covariance per detection; ``tests/test_tracker.py``
checks them against filterpy.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from guidance.models.kinematics import cv_process_noise, cv_transition

H_POS = np.hstack([np.eye(2), np.zeros((2, 2))])   # H = [I 0], measurement of position


@lru_cache(maxsize=64)
def _cv_matrices(dt_s: float, accel_var: float):
    f, q = cv_transition(dt_s), cv_process_noise(dt_s, accel_var)
    f.setflags(write=False)
    q.setflags(write=False)
    return f, q


def cv_matrices(dt_s: float, accel_var: float):
    """(F, Q) of the constant-velocity model over ``dt_s`` (cached, read-only)."""
    return _cv_matrices(float(dt_s), float(accel_var))


def predict(mean: np.ndarray, cov: np.ndarray, dt_s: float, accel_var: float):
    """x- = F x, P- = F P F' + Q over ``dt_s`` (mean (4,), cov (4, 4))."""
    f, q = cv_matrices(dt_s, accel_var)
    return f @ mean, f @ cov @ f.T + q


def update(mean: np.ndarray, cov: np.ndarray, z_ne_m: np.ndarray, r_ne_m2: np.ndarray):
    """Kalman update with a position measurement z (2,) of covariance R (2, 2).

    Returns ``(mean+, cov+, innovation (2,), S (2, 2))``; the covariance uses the Joseph form
    ``(I - K H) P (I - K H)' + K R K'``, as filterpy does, so it stays symmetric PSD.
    """
    y = z_ne_m - mean[:2]                          # y = z - H x
    pht = cov[:, :2]                               # P H'
    s = cov[:2, :2] + r_ne_m2                      # S = H P H' + R
    k = pht @ inv2(s)                              # K = P H' S^-1
    mean_post = mean + k @ y                       # x = x + K y
    i_kh = np.eye(4) - k @ H_POS
    cov_post = i_kh @ cov @ i_kh.T + k @ r_ne_m2 @ k.T
    return mean_post, 0.5 * (cov_post + cov_post.T), y, s


def inv2(s: np.ndarray) -> np.ndarray:
    """Inverse of a 2x2 matrix (closed form)."""
    det = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
    return np.array([[s[1, 1], -s[0, 1]], [-s[1, 0], s[0, 0]]]) / det


def gaussian_likelihood(y: np.ndarray, s: np.ndarray) -> float:
    """N(y; 0, S) for a 2-D innovation."""
    det = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
    return float(np.exp(-0.5 * mahalanobis2(y, s)) / (2.0 * np.pi * np.sqrt(det)))


def mahalanobis2(y: np.ndarray, s: np.ndarray) -> float:
    """y' S^-1 y."""
    return float(y @ inv2(s) @ y)
