"""One planning problem: the belief at plan time, packed for the batched cost kernel."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from guidance.config import Config
from guidance.models.camera import CameraGeometry
from guidance.models.fuel import FuelTable
from guidance.models.kinematics import cv_process_noise
from guidance.planner import cost as K

LAW_FAR_FOOTPRINTS = 4.0       # the lead-pursuit law's full-speed distance, in footprint widths


@dataclass(frozen=True)
class Belief:
    """What the planner knows at plan time.

    uav (4,) = (north_m, east_m, speed_m_s, heading_rad): the airspeed and the air heading;
    track_means (n_t, 4) = [x, y, vx, vy] in local NED; track_covs (n_t, 4, 4); wind_ne_m_s
    (2,) the wind the plan drifts in (where the air blows towards; default zeros, the paper's
    still air: ``planner.wind_aware`` false plans so in any wind); track_weights (n_t,) what
    each row counts for (default ones, a track each; a ring's components their weights, which
    sum to 1 per track: ``guidance.tracker.ring``); track_owner (n_t,) the track each row
    is part of (default: its own, 0..n_t - 1).
    """

    uav: np.ndarray
    track_means: np.ndarray
    track_covs: np.ndarray
    wind_ne_m_s: np.ndarray = field(default_factory=lambda: np.zeros(2))
    track_weights: np.ndarray | None = None
    track_owner: np.ndarray | None = None

    def __post_init__(self):
        uav = np.asarray(self.uav, dtype=float)
        means = np.asarray(self.track_means, dtype=float)
        covs = np.asarray(self.track_covs, dtype=float)
        if uav.shape != (4,):
            raise ValueError(f"belief.uav: expected shape (4,), got {uav.shape}")
        if means.ndim != 2 or means.shape[1] != 4 or means.shape[0] < 1:
            raise ValueError(f"belief.track_means: expected shape (n, 4), got {means.shape}")
        if covs.shape != (means.shape[0], 4, 4):
            raise ValueError(f"belief.track_covs: expected shape {(means.shape[0], 4, 4)}, "
                             f"got {covs.shape}")
        wind = np.asarray(self.wind_ne_m_s, dtype=float)
        if wind.shape != (2,):
            raise ValueError(f"belief.wind_ne_m_s: expected shape (2,), got {wind.shape}")
        if not (np.all(np.isfinite(uav)) and np.all(np.isfinite(means))
                and np.all(np.isfinite(covs)) and np.all(np.isfinite(wind))):
            raise ValueError("belief: values must be finite")
        weights = np.ones(len(means)) if self.track_weights is None \
            else np.asarray(self.track_weights, dtype=float)
        if weights.shape != (len(means),) or not np.all(np.isfinite(weights)) \
                or np.any(weights <= 0.0):
            raise ValueError(f"belief.track_weights: expected {len(means)} positive weights, "
                             f"got {self.track_weights!r}")
        owner = np.arange(len(means)) if self.track_owner is None \
            else np.asarray(self.track_owner, dtype=int)
        if owner.shape != (len(means),):
            raise ValueError(f"belief.track_owner: expected {len(means)} track numbers, got "
                             f"{self.track_owner!r}")
        object.__setattr__(self, "track_weights", weights)
        object.__setattr__(self, "track_owner", owner)
        object.__setattr__(self, "wind_ne_m_s", wind)
        object.__setattr__(self, "uav", uav)
        object.__setattr__(self, "track_means", means)
        object.__setattr__(self, "track_covs", covs)

    @property
    def n_tracks(self) -> int:
        """Tracks the rows stand for: the weights' sum, rounded (a ring's rows are one)."""
        return max(1, round(float(self.track_weights.sum())))


@dataclass
class CostModel:
    """Everything in equation 6 that does not depend on the belief, built once per config."""

    horizon: int
    step_s: float
    max_accel: float
    max_bank: float
    prm: np.ndarray
    q_mat: np.ndarray
    fuel: FuelTable
    unit_pts: np.ndarray
    n_outer: int
    reach_m: float
    footprint_half_m: tuple = field(default=(0.0, 0.0))  # (along, cross) wings level
    q_tail: np.ndarray = field(default_factory=lambda: np.zeros((4, 4)))  # a tail step's Q

    @property
    def tail_steps(self) -> int:
        """Steps the base law flies past the horizon (lookahead mode; 0: none)."""
        return int(self.prm[K.I_TAIL_N])

    @property
    def tail_step_s(self) -> float:
        return float(self.prm[K.I_TAIL_DT])

    @property
    def turn_factor(self) -> float:
        """k of the turn the plans assume, ``theta' = theta + k g dt tan(phi) / V``."""
        return float(self.prm[K.I_TURN])

    @classmethod
    def from_config(cls, cfg: Config, frames_per_step: int = 1,
                    turn_factor: float = 1.0) -> CostModel:
        """The model of ``cfg``; ``turn_factor`` is the airframe's measured k
        (``guidance.turn_fit``; 1, the paper's coordinated turn, for every in-process run)."""
        pl, cam = cfg.planner, cfg.camera
        geo = CameraGeometry.from_sensor(cam.sensor_width_mm, cam.sensor_height_mm,
                                         cam.focal_length_mm)
        fuel = FuelTable.of(cfg.fuel.table)            # fuel.table_file, or Table I
        alt = cfg.scenario.altitude_m
        prm = np.zeros(K.N_PRM)
        prm[K.I_STEP_S] = pl.step_s
        prm[K.I_MIN_V], prm[K.I_MAX_V] = cfg.uav.min_speed_m_s, cfg.uav.max_speed_m_s
        prm[K.I_ALT] = alt
        prm[K.I_TAN_W], prm[K.I_TAN_H] = geo.tan_half_w, geo.tan_half_h
        prm[K.I_RANGE_FRAC] = cam.range_sigma_frac
        prm[K.I_ANGLE_SIG] = cam.angle_sigma_rad
        prm[K.I_REFF_B] = cam.r_eff_b_m
        prm[K.I_LAMBDA1], prm[K.I_LAMBDA2] = pl.lambda1, pl.lambda2
        prm[K.I_GAMMA] = pl.wtp_gamma
        prm[K.I_ROBUST] = 1.0 if cfg.expects_detection else 0.0
        prm[K.I_FRAMES] = float(frames_per_step)
        prm[K.I_BANKED_RAD] = fuel.banked_rad
        prm[K.I_TURN] = turn_factor
        half_along, half_cross = alt * geo.tan_half_h, alt * geo.tan_half_w
        if cfg.mode == "lookahead":
            prm[K.I_TAIL_N], prm[K.I_TAIL_DT] = pl.tail_steps, pl.tail_step_s
            prm[K.I_CAPTURE_M] = half_along                  # as the lead-pursuit baseline's
            prm[K.I_FAR_M] = LAW_FAR_FOOTPRINTS * 2.0 * half_cross
            prm[K.I_MAX_ACCEL], prm[K.I_MAX_BANK] = cfg.uav.max_accel_m_s2, cfg.uav.max_bank_rad
            prm[K.I_TAN_MAX_BANK] = math.tan(cfg.uav.max_bank_rad)
        return cls(
            horizon=pl.horizon_steps,
            step_s=pl.step_s,
            max_accel=cfg.uav.max_accel_m_s2,
            max_bank=cfg.uav.max_bank_rad,
            prm=prm,
            q_mat=cv_process_noise(pl.step_s, cfg.tracker.accel_noise_var_m2_s4),
            fuel=fuel,
            unit_pts=K.pvis_unit_points(pl.pvis_rings, pl.pvis_per_ring),
            n_outer=pl.pvis_per_ring,
            reach_m=float(K.visible_reach_m(alt, cfg.uav.max_bank_rad, geo.tan_half_w,
                                            geo.tan_half_h)),
            footprint_half_m=(half_along, half_cross),
            q_tail=cv_process_noise(pl.tail_step_s, cfg.tracker.accel_noise_var_m2_s4),
        )

    @property
    def lower(self) -> np.ndarray:
        """Lower bounds (H, 2) of the controls (accel_m_s2, bank_rad)."""
        return np.tile([-self.max_accel, -self.max_bank], (self.horizon, 1))

    @property
    def upper(self) -> np.ndarray:
        return np.tile([self.max_accel, self.max_bank], (self.horizon, 1))

    def problem(self, belief: Belief) -> Problem:
        return Problem(self, belief)


class Problem:
    """The cost of equation 6 for one belief, over batches of control sequences (n, H, 2)."""

    def __init__(self, model: CostModel, belief: Belief):
        self.model = model
        self.belief = belief
        h, dt = model.horizon, model.step_s
        steps = np.arange(h + 1)[:, None, None] * dt
        if model.tail_steps:                  # then the tail's steps, past the horizon
            tail = h * dt + np.arange(1, model.tail_steps + 1) * model.tail_step_s
            steps = np.concatenate([steps, tail[:, None, None]])
        means = belief.track_means
        # nominal means xi_{k+1} = F xi_k: positions at steps 0..H, (H + 1, n_t, 2)
        self.nominal_pos = np.ascontiguousarray(means[None, :, :2] + steps * means[None, :, 2:])
        self.cov0 = np.ascontiguousarray(belief.track_covs)
        self.spread = ring_spread(self.nominal_pos, means[:, 2:], belief.track_weights,
                                  belief.track_owner)
        self.n_evals = 0
        m = model
        # batch_cost's arguments after the controls, up to its outputs (the same for every
        # batch of this belief: the kernel's own calls, the search's and the polish's)
        self.kernel_args = (belief.uav, belief.wind_ne_m_s, self.nominal_pos, self.cov0,
                            belief.track_weights, belief.track_owner, self.spread, m.q_mat,
                            m.q_tail, m.prm, m.fuel.speed_m_s, m.fuel.level_w,
                            m.fuel.banked_w, m.unit_pts, m.n_outer, m.reach_m)
        self._no_traj = np.zeros((0, h + 1, 4))
        self._no_trace = np.zeros((0, h, means.shape[0]))

    def cost(self, controls: np.ndarray) -> np.ndarray:
        """Costs (n,) of controls (n, H, 2), already inside the bounds."""
        controls = np.ascontiguousarray(controls, dtype=float)
        out = np.empty(controls.shape[0])
        self._run(controls, out, self._no_traj, self._no_trace)
        return out

    def rollout(self, controls: np.ndarray):
        """Cost, UAV trajectory (H + 1, 4) and traces (H, n_t) of one sequence (H, 2)."""
        controls = np.ascontiguousarray(controls[None], dtype=float)
        out = np.empty(1)
        traj = np.empty((1, self.model.horizon + 1, 4))
        trace = np.empty((1, self.model.horizon, self.cov0.shape[0]))
        self._run(controls, out, traj, trace)
        return float(out[0]), traj[0], trace[0]

    def _run(self, controls, out, traj, trace):
        self.n_evals += controls.shape[0]
        K.batch_cost(controls, *self.kernel_args, out, traj, trace)


def ring_spread(nominal_pos: np.ndarray, velocities: np.ndarray, weights: np.ndarray,
                owner: np.ndarray) -> np.ndarray:
    """(steps, n_t): at each step, the spread of each row's track, ``sum_k w_k |x_k - x|^2``
    over its rows' nominal positions and velocities about their weighted mean (0 for a track
    of one row)."""
    out = np.zeros(nominal_pos.shape[:2])
    if len(np.unique(owner)) == len(owner):          # no ring: every track one row
        return out
    for o in np.unique(owner):
        rows = np.flatnonzero(owner == o)
        if len(rows) < 2:
            continue
        w = weights[rows] / weights[rows].sum()
        pos = nominal_pos[:, rows]                                   # (steps, k, 2)
        d_pos = pos - np.einsum("k,skd->sd", w, pos)[:, None]
        d_vel = velocities[rows] - w @ velocities[rows]
        out[:, rows] = (np.einsum("k,skd->s", w, d_pos ** 2)
                        + float(w @ np.sum(d_vel ** 2, axis=1)))[:, None]
    return np.ascontiguousarray(out)
