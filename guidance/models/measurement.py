"""Range/angle measurement covariance with the effective distance (paper III, after eq. 3)."""

from __future__ import annotations

import math

from numba import njit


@njit(cache=True)
def measurement_cov(d_north_m, d_east_m, range_sigma_frac, angle_sigma_rad, r_eff_b_m):
    """Measurement covariance R (2x2, returned as ``(r_nn, r_ne, r_ee)``) of a target at
    horizontal offset ``d`` from the UAV.

    ``r_eff = sqrt(r^2 + b^2)``, ``sigma_range = p r_eff``, ``sigma_angle = q r_eff``,
    ``R = M diag(sigma_range^2, sigma_angle^2) M^T`` with ``M`` the rotation by the bearing
    ``alpha`` from the UAV to the target. Eigenvalues: ``sigma_range^2``, ``sigma_angle^2``.
    """
    r2 = d_north_m * d_north_m + d_east_m * d_east_m
    r_eff2 = r2 + r_eff_b_m * r_eff_b_m                     # r_eff^2 = r^2 + b^2
    var_r = range_sigma_frac * range_sigma_frac * r_eff2    # sigma_range^2
    var_a = angle_sigma_rad * angle_sigma_rad * r_eff2      # sigma_angle^2
    if r2 > 0.0:
        r = math.sqrt(r2)
        c, s = d_north_m / r, d_east_m / r                  # cos(alpha), sin(alpha)
    else:
        c, s = 1.0, 0.0
    r_nn = c * c * var_r + s * s * var_a                    # M diag M^T
    r_ne = c * s * (var_r - var_a)
    r_ee = s * s * var_r + c * c * var_a
    return r_nn, r_ne, r_ee
