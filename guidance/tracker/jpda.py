"""Joint probabilistic data association (Bar-Shalom and Fortmann), by exact enumeration.

A joint event assigns each detection to clutter or to one track, each track at most one
detection, and only inside the gates. Its weight is

    P(theta) ~ prod_{j -> t} [P_D,t N(z_j; H x_t, S_tj) / lambda]  prod_{t missed} (1 - P_D,t)

with ``lambda`` the clutter density (per m^2). The marginal ``beta[t, j]`` sums the weights of
the events that give detection ``j`` to track ``t``; ``beta[t, -1]`` is the miss. With a
handful of tracks and detections per frame (the case here) enumeration is exact and cheap;
``tests/test_jpda.py`` checks it against brute force over all assignments.
"""

from __future__ import annotations

import numpy as np

MAX_EVENTS = 200_000


def association_weights(likelihood: np.ndarray, gated: np.ndarray, p_detect: np.ndarray,
                        clutter_density: float) -> np.ndarray:
    """Marginal association probabilities (n_t, n_d + 1); the last column is the miss.

    likelihood (n_t, n_d): N(z_j; H x_t, S_tj); gated (n_t, n_d): pair allowed;
    p_detect (n_t,): detection probability of each track this frame (in (0, 1)).
    """
    n_t, n_d = likelihood.shape
    ratio = np.where(gated, p_detect[:, None] * likelihood / clutter_density, 0.0)
    miss = 1.0 - p_detect
    beta = np.zeros((n_t, n_d + 1))
    assign = np.full(n_d, -1)
    used = np.zeros(n_t, dtype=bool)
    count = [0]

    def recurse(j: int, weight: float) -> None:
        if j == n_d:
            count[0] += 1
            if count[0] > MAX_EVENTS:
                raise RuntimeError("JPDA: too many joint events (raise the gate or cut clutter)")
            w = weight * np.prod(miss[~used])
            for jj in range(n_d):
                if assign[jj] >= 0:
                    beta[assign[jj], jj] += w
            beta[~used, n_d] += w
            return
        recurse(j + 1, weight)                      # detection j is clutter
        for t in range(n_t):
            if not used[t] and ratio[t, j] > 0.0:
                used[t] = True
                assign[j] = t
                recurse(j + 1, weight * ratio[t, j])
                used[t] = False
                assign[j] = -1

    recurse(0, 1.0)
    total = beta[0].sum() if n_t else 0.0
    if total <= 0.0 or not np.isfinite(total):
        beta[:] = 0.0
        beta[:, n_d] = 1.0
        return beta
    return beta / total
