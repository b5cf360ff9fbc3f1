"""The simulated world, stepped with the shared models of ``guidance.models``.

Pure functions and small value objects: ``step_uav`` and ``step_targets`` advance the truth,
``AirMass`` is the wind the UAV flies in, ``Camera.observe`` turns the truth into a frame of
unlabeled detections, ``make_scenario`` draws a run's start from the SPEC's generator. All
randomness comes from the caller's ``numpy.random.Generator``; the air mass's from a stream of
its own (``AirMass.from_config``), so that wind changes no other draw.

The UAV flies in the air mass: ``UavState.speed_m_s`` is the airspeed and ``heading_rad`` the
air heading, which is the body's yaw (no sideslip): the bank turns the air velocity, the power
is the airspeed's, the camera looks from the ground position along the body's attitude; the
wind adds to the air velocity over the ground (``guidance.models.kinematics.uav_step``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from guidance.config import Config, ScenarioConfig
from guidance.models.camera import (
    CameraGeometry,
    footprint_corners_ned_m,
    in_fov,
    points_in_quad,
)
from guidance.models.frame import Frame
from guidance.models.kinematics import ground_velocity_ne_m_s, uav_step
from guidance.models.measurement import measurement_cov
from guidance.models.wind import GUST_TAU_S, gust_step, wind_ne_m_s


@dataclass(frozen=True)
class UavState:
    """Ground position, airspeed, air heading (the body's yaw) and bank."""

    north_m: float
    east_m: float
    speed_m_s: float
    heading_rad: float
    bank_rad: float = 0.0

    def as_array(self) -> np.ndarray:
        """(4,) = (north_m, east_m, speed_m_s, heading_rad), the planner's UAV state."""
        return np.array([self.north_m, self.east_m, self.speed_m_s, self.heading_rad])


def step_uav(uav: UavState, accel_m_s2: float, bank_rad: float, dt_s: float,
             cfg: Config, wind_ne: tuple[float, float] = (0.0, 0.0)) -> UavState:
    """The paper's kinematics over ``dt_s`` in the wind ``wind_ne`` (m/s, held over the
    step), bank taken at once (the paper's model)."""
    n, e, v, h = uav_step(uav.north_m, uav.east_m, uav.speed_m_s, uav.heading_rad,
                          accel_m_s2, bank_rad, dt_s, cfg.uav.min_speed_m_s,
                          cfg.uav.max_speed_m_s, wind_ne[0], wind_ne[1])
    h = math.remainder(h, 2.0 * math.pi)
    return UavState(n, e, v, h, bank_rad)


class AirMass:
    """The world's wind: the scenario's steady wind plus a Gauss-Markov gust
    (``guidance.models.wind``), held over each tick and stepped after it.

    Still air (``scenario.wind_on`` false, the default) has no generator and draws nothing.
    Otherwise the draws come from a stream of the run's seed of their own (its SeedSequence's
    first spawn, independent of the run's generator): the direction when it is ``random``
    (uniform), then the gust's start (its stationary N(0, sigma^2)), then each step's gust.
    """

    def __init__(self, sc: ScenarioConfig, seed: int):
        self.gust_sigma_m_s = sc.gust_sigma_m_s
        self.gust_ne_m_s = np.zeros(2)
        self.rng = None
        from_deg = sc.wind_from_deg
        if sc.wind_on:
            self.rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(1)[0])
            if from_deg == "random":
                from_deg = self.rng.uniform(0.0, 360.0)
            if self.gust_sigma_m_s > 0:
                self.gust_ne_m_s = self.gust_sigma_m_s * self.rng.standard_normal(2)
        self.from_deg = 0.0 if from_deg == "random" else float(from_deg)   # calm: none drawn
        self.mean_ne_m_s = wind_ne_m_s(sc.wind_speed_m_s, math.radians(self.from_deg)) \
            if sc.wind_speed_m_s > 0 else np.zeros(2)

    @property
    def wind_ne_m_s(self) -> tuple[float, float]:
        """(w_n, w_e) m/s now: the steady wind plus the gust (where the air blows towards)."""
        w = self.mean_ne_m_s + self.gust_ne_m_s
        return float(w[0]), float(w[1])

    def step(self, dt_s: float) -> None:
        if self.gust_sigma_m_s > 0:
            self.gust_ne_m_s = gust_step(self.gust_ne_m_s, dt_s, self.gust_sigma_m_s,
                                         GUST_TAU_S, self.rng)

    def ground_velocity(self, uav: UavState) -> tuple[float, float]:
        """(v_n, v_e) of ``uav`` over the ground now: its air velocity plus the wind."""
        return ground_velocity_ne_m_s(uav.speed_m_s, uav.heading_rad, self.wind_ne_m_s)


def step_targets(targets: np.ndarray, dt_s: float) -> np.ndarray:
    """Constant-velocity truth (n, 4) = [x, y, vx, vy] over ``dt_s``."""
    out = targets.copy()
    out[:, :2] += dt_s * targets[:, 2:]
    return out


class Camera:
    """The body-fixed downward camera with the SPEC's noise, detection and clutter models."""

    def __init__(self, cfg: Config):
        c = cfg.camera
        self.geo = CameraGeometry.from_sensor(c.sensor_width_mm, c.sensor_height_mm,
                                              c.focal_length_mm)
        self.altitude_m = cfg.scenario.altitude_m
        self.p_detect = c.p_detect
        self.clutter_per_frame = c.clutter_per_frame
        self.noise = (c.range_sigma_frac, c.angle_sigma_rad, c.r_eff_b_m)

    def footprint(self, uav: UavState) -> np.ndarray:
        return footprint_corners_ned_m(uav.north_m, uav.east_m, self.altitude_m, uav.bank_rad,
                                       uav.heading_rad, self.geo.tan_half_w,
                                       self.geo.tan_half_h)

    def visible(self, uav: UavState, targets: np.ndarray) -> np.ndarray:
        """(n,) which targets are in view (exact projective test, pitch 0)."""
        return np.array([
            in_fov(t[0] - uav.north_m, t[1] - uav.east_m, self.altitude_m, uav.bank_rad, 0.0,
                   uav.heading_rad, self.geo.tan_half_w, self.geo.tan_half_h)
            for t in targets], dtype=bool)

    def observe(self, uav: UavState, targets: np.ndarray, t_s: float,
                rng: np.random.Generator) -> tuple[Frame, np.ndarray]:
        """A frame at ``t_s`` and the mask (n_targets,) of targets detected in it.

        Each visible target is detected with probability ``p_detect`` at its true position
        plus ``N(0, R(true offset))``; the reported covariance is ``R`` at the measured
        offset (the camera does not know the truth). Clutter: Poisson count, uniform over the
        footprint. Detections are shuffled: they carry no label.
        """
        vis = self.visible(uav, targets)
        detected = vis.copy()
        if self.p_detect < 1.0:
            detected &= rng.random(len(targets)) < self.p_detect
        pos, covs = [], []
        for t in np.flatnonzero(detected):
            d = targets[t, :2] - (uav.north_m, uav.east_m)
            r_true = _cov(measurement_cov(d[0], d[1], *self.noise))
            z = targets[t, :2] + np.linalg.cholesky(r_true) @ rng.standard_normal(2)
            dz = z - (uav.north_m, uav.east_m)
            pos.append(z)
            covs.append(_cov(measurement_cov(dz[0], dz[1], *self.noise)))
        fp = self.footprint(uav)
        if self.clutter_per_frame > 0:
            for z in _uniform_in_quad(fp, rng.poisson(self.clutter_per_frame), rng):
                dz = z - (uav.north_m, uav.east_m)
                pos.append(z)
                covs.append(_cov(measurement_cov(dz[0], dz[1], *self.noise)))
        order = rng.permutation(len(pos)) if len(pos) > 1 else np.arange(len(pos))
        frame = Frame(
            t_s=t_s,
            positions_ne_m=np.array(pos, dtype=float).reshape(-1, 2)[order],
            covs_ne_m2=np.array(covs, dtype=float).reshape(-1, 2, 2)[order],
            footprint_ne_m=fp,
        )
        return frame, detected


def _cov(r) -> np.ndarray:
    r_nn, r_ne, r_ee = r
    return np.array([[r_nn, r_ne], [r_ne, r_ee]])


def _uniform_in_quad(corners: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n points uniform in a convex quad (rejection from its bounding box)."""
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    out = np.empty((0, 2))
    while len(out) < n:
        cand = rng.uniform(lo, hi, size=(2 * n + 4, 2))
        out = np.vstack([out, cand[points_in_quad(cand, corners)]])
    return out[:n]


@dataclass(frozen=True)
class Scenario:
    uav: UavState
    targets: np.ndarray        # (n, 4) truth [x, y, vx, vy]
    track_means: np.ndarray    # (n, 4) initial tracks
    track_covs: np.ndarray     # (n, 4, 4)


def make_scenario(cfg: Config, rng: np.random.Generator) -> Scenario:
    """The SPEC's scenario generator (pinned so that runs compare).

    UAV at the origin at ``uav.initial_speed_m_s`` with a uniform heading; each target
    uniform within ``target_spawn_radius_m`` of the UAV; the first target's heading uniform,
    each further one the first's plus a uniform offset in +-``heading_spread_deg``; tracks at
    the true position plus N(0, sigma^2), velocity 0, covariance diag(var_p, var_p, var_v,
    var_v).
    """
    sc = cfg.scenario
    n = sc.n_targets
    uav = UavState(0.0, 0.0, cfg.uav.initial_speed_m_s, rng.uniform(-math.pi, math.pi), 0.0)
    radius = sc.target_spawn_radius_m * np.sqrt(rng.random(n))   # uniform in the disc
    bearing = rng.uniform(-math.pi, math.pi, n)
    pos = np.column_stack([radius * np.cos(bearing), radius * np.sin(bearing)])
    heading0 = rng.uniform(-math.pi, math.pi)
    spread = math.radians(sc.heading_spread_deg)
    headings = heading0 + np.concatenate([[0.0], rng.uniform(-spread, spread, n - 1)])
    vel = sc.target_speed_m_s * np.column_stack([np.cos(headings), np.sin(headings)])
    targets = np.hstack([pos, vel])
    means = np.hstack([pos + rng.normal(0.0, sc.init_pos_sigma_m, (n, 2)), np.zeros((n, 2))])
    cov = np.diag([sc.init_pos_var_m2, sc.init_pos_var_m2, sc.init_vel_var_m2_s2,
                   sc.init_vel_var_m2_s2])
    return Scenario(uav, targets, means, np.repeat(cov[None], n, axis=0))
