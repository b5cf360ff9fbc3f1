"""UAV kinematics (paper IV-A, flown in an air mass) and the constant-velocity target model
(paper eq. 2)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GRAVITY_M_S2 = 9.80665


@njit(cache=True, fastmath=False)
def uav_step(north_m, east_m, speed_m_s, heading_rad, accel_m_s2, bank_rad, dt_s,
             min_speed_m_s, max_speed_m_s, wind_n_m_s=0.0, wind_e_m_s=0.0, turn_factor=1.0):
    """One explicit-Euler step of the paper's kinematics in an air mass (old values on the
    right). ``speed_m_s`` is the airspeed and ``heading_rad`` the air heading (the body's
    yaw); the wind ``(w_n, w_e)`` (where the air blows towards, held over the step) carries
    the aircraft over the ground:

    p' = p + V dt cos(theta) + w_n dt,  q' = q + V dt sin(theta) + w_e dt,
    theta' = theta + k g dt tan(phi) / V,  V' = clip(V + a dt, Vmin, Vmax).

    Without wind (the default, the paper's still air and the planner's model) the drift terms
    add an exact zero. ``turn_factor`` is k, the airframe's measured turn per coordinated turn
    (``guidance.turn_fit``); its default 1 is the paper's coordinated turn, and multiplies
    exactly (``1.0 * g == g``), so the paper's numbers stay bit for bit.
    Returns ``(north_m, east_m, speed_m_s, heading_rad)`` after ``dt_s``.
    """
    return uav_step_cs(north_m, east_m, speed_m_s, heading_rad, math.cos(heading_rad),
                       math.sin(heading_rad), accel_m_s2, bank_rad, dt_s, min_speed_m_s,
                       max_speed_m_s, wind_n_m_s, wind_e_m_s, turn_factor)


@njit(cache=True, fastmath=False)
def uav_step_cs(north_m, east_m, speed_m_s, heading_rad, cos_heading, sin_heading, accel_m_s2,
                bank_rad, dt_s, min_speed_m_s, max_speed_m_s, wind_n_m_s, wind_e_m_s,
                turn_factor):
    """``uav_step`` with the heading's cosine and sine given (the planner's cost kernel has
    them from the look at the step's start, so each step takes two fewer of them)."""
    n1 = north_m + speed_m_s * dt_s * cos_heading + wind_n_m_s * dt_s      # p += V T cos
    e1 = east_m + speed_m_s * dt_s * sin_heading + wind_e_m_s * dt_s       # q += V T sin
    h1 = heading_rad + turn_factor * GRAVITY_M_S2 * dt_s * math.tan(bank_rad) / speed_m_s
    v1 = speed_m_s + accel_m_s2 * dt_s                        # V += a T, clipped
    if v1 < min_speed_m_s:
        v1 = min_speed_m_s
    elif v1 > max_speed_m_s:
        v1 = max_speed_m_s
    return n1, e1, v1, h1


def ground_velocity_ne_m_s(speed_m_s: float, heading_rad: float,
                           wind_ne_m_s=(0.0, 0.0)) -> tuple[float, float]:
    """(v_n, v_e) over the ground: the air velocity plus the wind,
    ``v = V (cos(theta), sin(theta)) + w``."""
    return (speed_m_s * math.cos(heading_rad) + wind_ne_m_s[0],
            speed_m_s * math.sin(heading_rad) + wind_ne_m_s[1])


def cv_transition(dt_s: float) -> np.ndarray:
    """Constant-velocity transition F (4, 4) for the state [x, y, vx, vy]."""
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt_s
    return f


def cv_process_noise(dt_s: float, accel_var_m2_s4: float) -> np.ndarray:
    """Discrete white-noise acceleration Q (4, 4) for [x, y, vx, vy].

    Same matrix as filterpy's ``Q_discrete_white_noise(dim=2, dt, var, block_size=2,
    order_by_dim=False)``: per axis ``var * [[dt^4/4, dt^3/2], [dt^3/2, dt^2]]``.
    """
    q = np.zeros((4, 4))
    q_pp = accel_var_m2_s4 * dt_s**4 / 4.0
    q_pv = accel_var_m2_s4 * dt_s**3 / 2.0
    q_vv = accel_var_m2_s4 * dt_s**2
    for i in range(2):
        q[i, i] = q_pp
        q[i, i + 2] = q[i + 2, i] = q_pv
        q[i + 2, i + 2] = q_vv
    return q
