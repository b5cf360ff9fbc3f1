"""The air mass: a steady wind, its "from" direction, and a first-order Gauss-Markov gust.

The wind is the air's velocity over the ground, ``wind_ne_m_s (2,) = (north, east)`` in m/s:
the direction it blows towards. Meteorology and MAVLink's WIND message (ardupilotmega 168)
give the direction it comes FROM, clockwise from north, so a wind "from 270 deg" (a westerly)
blows towards the east: ``w = -speed (cos(from), sin(from))``.

The gust is a first-order Gauss-Markov process per horizontal axis (the first-order form of
the Dryden model), discretised exactly so that its spread does not depend on the step:

    g' = g exp(-dt / tau) + sigma sqrt(1 - exp(-2 dt / tau)) n,   n ~ N(0, I_2),

stationary with ``E[g g'] = sigma^2 I``, correlation ``exp(-|t| / tau)``. ``GUST_TAU_S`` is
MIL-F-8785C's turbulence length above 2000 ft (1750 ft, 533 m) over a 20 m/s airspeed.
"""

from __future__ import annotations

import math

import numpy as np

GUST_TAU_S = 533.4 / 20.0              # L_u / V: 1750 ft at 20 m/s, about 27 s


def wind_ne_m_s(speed_m_s: float, from_rad: float) -> np.ndarray:
    """(2,) the wind vector (where it blows towards) of a wind of ``speed_m_s`` from
    ``from_rad`` (clockwise from north): ``w = -speed (cos(from), sin(from))``."""
    return np.array([-speed_m_s * math.cos(from_rad), -speed_m_s * math.sin(from_rad)])


def wind_from(wind_ne: np.ndarray) -> tuple[float, float]:
    """(speed_m_s, from_rad in [0, 2 pi)) of a wind vector; calm (0, 0) is "from" north."""
    speed = math.hypot(wind_ne[0], wind_ne[1])
    from_rad = math.atan2(-wind_ne[1], -wind_ne[0]) % (2.0 * math.pi) if speed > 0 else 0.0
    return speed, from_rad


def gust_step(gust_ne: np.ndarray, dt_s: float, sigma_m_s: float, tau_s: float,
              rng: np.random.Generator) -> np.ndarray:
    """The gust (2,) ``dt_s`` later (the exact discretisation in the module's docstring); a
    batch ``(n, 2)`` of independent gusts steps alike."""
    phi = math.exp(-dt_s / tau_s)                                   # exp(-dt / tau)
    noise = rng.standard_normal(np.shape(gust_ne))
    return phi * gust_ne + sigma_m_s * math.sqrt(1.0 - phi * phi) * noise
