"""Baseline guidance laws, selectable as ``planner.kind`` beside NBO, for the experiments.

The paper compares with none of these; they are what a tracking engineer would fly instead.
Every one steers from the tracker's estimates (the ``Belief``: track means and covariances),
never from the truth, and returns a ``PlanResult`` like the NBO planner: the controls for the
whole horizon, found by flying the law forward over the nominal (constant-velocity) target
predictions with the shared kinematics (``uav_step``), and the cost of equation 6 of those
controls, evaluated once with the same ``CostModel`` for reference.

* ``lead_pursuit``: steer toward the predicted position ``LEAD_S`` seconds ahead of the
  *centroid* of the tracks (for one target, the target). The centroid rather than the most
  uncertain track: lead pursuit is the geometric law that ignores uncertainty; the
  uncertainty-driven choice is ``greedy_worst``. Inside the capture radius (the wings-level
  footprint's along-track half-length) the wings stay level, so the UAV flies over the aim
  point instead of circling it at full bank, which would swing the body-fixed camera off it.
* ``vector_field``: Lawrence's Lyapunov guidance vector field for a standoff circle of radius
  ``R`` around the tracks' centroid, moving with their mean velocity (Frew, Lawrence and
  Morris, JGCD 2008: the field is relative to the target and the target's velocity is added).
  Radius: a right-hand orbit banks ``phi`` with ``tan(phi) = V^2 / (g R)`` and so tilts the
  camera axis outward by ``phi``, while the target at the centre sits ``atan(R / h)`` inward
  of the nadir; the target's angle off the camera axis, ``atan(R / h) + atan(V^2 / (g R))``,
  is least at ``R = sqrt(h V^2 / g)`` (V the minimum speed), where it is
  ``2 atan(sqrt(V^2 / (g h)))``. That is inside the camera's cross-track half-FOV (25.25 deg)
  when ``h >= ~522 m`` at 16 m/s: at 1000 m the orbit keeps the target in view with 6.9 deg
  to spare; at 200 and 500 m no steady orbit around the target can (25.7 deg at 500 m), and
  ``R`` is the closest miss: the body-fixed camera is the limit, not the law.
* ``greedy_worst``: fly toward the current estimate of the track with the largest position
  covariance trace (re-chosen at every plan), with the same capture radius; for one target
  this is pure pursuit (no lead).
* ``straight_level``: wings level, decelerating at the limit to the minimum speed and holding
  it: the energy floor (16 m/s wings level is 98.33 W, 10.93 Wh over 400 s).

Speed, for the three steering laws: the minimum speed (the most frugal, Table I), except when
the aim point is more than ``FAR_FOOTPRINTS`` footprint widths away, where they accelerate to
the maximum speed to close the distance. Bank: the deadbeat turn that reaches the desired
heading in one step (``phi = atan(V dpsi / (g T))``), clipped to the bank limit.

In wind (``Belief.wind_ne_m_s``, where ``planner.wind_aware`` gives the planner one) the laws
steer the ground track: the air heading that makes the ground velocity point along the
wanted direction ``g`` is that of ``a = u + s g`` with ``|a| = V`` and ``u = v_c - w`` (the
aim's own velocity less the wind), ``s = -g.u + sqrt((g.u)^2 - |u|^2 + V^2)`` (the vector
field's formula, the wind taken like a moving centre); the roll-out drifts with the wind.
"""

from __future__ import annotations

import math

import numpy as np

from guidance.models.kinematics import GRAVITY_M_S2, uav_step
from guidance.planner import cost as K
from guidance.planner.problem import Belief, CostModel
from guidance.planner.result import PlanResult

LEAD_S = 4.0               # lead pursuit: aim this far ahead (one replanning period)
FAR_FOOTPRINTS = 4.0       # beyond this many wings-level footprint widths: full speed


def _wrap(angle_rad: float) -> float:
    return math.remainder(angle_rad, 2.0 * math.pi)


def standoff_radius_m(altitude_m: float, speed_m_s: float) -> float:
    """The orbit radius that keeps the centre closest to the camera axis: sqrt(h V^2 / g)."""
    return math.sqrt(altitude_m * speed_m_s**2 / GRAVITY_M_S2)


def orbit_off_axis_rad(radius_m: float, altitude_m: float, speed_m_s: float) -> float:
    """Angle between the camera axis and the orbit's centre in a steady coordinated orbit:
    atan(R / h) inward of the nadir plus the bank atan(V^2 / (g R)) tilting the axis out."""
    return math.atan(radius_m / altitude_m) + math.atan(speed_m_s**2 / (GRAVITY_M_S2 * radius_m))


class _Law:
    """Shared machinery: limits from the cost model, forward roll-out, result."""

    name = "baseline"

    def __init__(self, model: CostModel):
        self.model = model
        self.min_v = float(model.prm[K.I_MIN_V])
        self.max_v = float(model.prm[K.I_MAX_V])
        self.alt_m = float(model.prm[K.I_ALT])
        self.capture_m = float(model.footprint_half_m[0])        # along-track half, level
        self.far_m = FAR_FOOTPRINTS * 2.0 * float(model.footprint_half_m[1])
        self.wind = (0.0, 0.0)                      # the belief's, set by each plan

    def plan(self, belief: Belief, warm_start: np.ndarray | None = None) -> PlanResult:
        m = self.model
        n, e, v, hd = (float(x) for x in belief.uav)
        self.wind = (float(belief.wind_ne_m_s[0]), float(belief.wind_ne_m_s[1]))
        controls = np.empty((m.horizon, 2))
        for k in range(m.horizon):
            t_s = k * m.step_s
            accel, bank = self.control(belief, t_s, n, e, v, hd)
            accel = min(m.max_accel, max(-m.max_accel, accel))
            bank = min(m.max_bank, max(-m.max_bank, bank))
            controls[k] = accel, bank
            n, e, v, hd = uav_step(n, e, v, hd, accel, bank, m.step_s, self.min_v, self.max_v,
                                   self.wind[0], self.wind[1], m.turn_factor)
        problem = m.problem(belief)
        cost, traj, traces = problem.rollout(controls)
        return PlanResult(True, cost, controls, traj, traces, problem.n_evals, self.name)

    def control(self, belief, t_s, n, e, v, hd) -> tuple[float, float]:
        raise NotImplementedError

    # helpers
    def ahead(self, n, e, v, hd) -> tuple[float, float]:
        """Where the current step ends: the heading decided now first acts from there
        (explicit Euler, old heading on the right: p' = p + V T (cos theta, sin theta))."""
        t, (wn, we) = self.model.step_s, self.wind
        return n + v * t * math.cos(hd) + wn * t, e + v * t * math.sin(hd) + we * t

    def steer(self, heading_rad: float, desired_rad: float, speed_m_s: float) -> float:
        """Deadbeat bank: heading ``desired`` at the end of the step, tan(phi) = V dpsi/(k g T)."""
        rate = _wrap(desired_rad - heading_rad) / self.model.step_s
        return math.atan(speed_m_s * rate / (self.model.turn_factor * GRAVITY_M_S2))

    def speed_accel(self, speed_m_s: float, distance_m: float) -> float:
        want = self.max_v if distance_m > self.far_m else self.min_v
        return (want - speed_m_s) / self.model.step_s

    def toward(self, n, e, v, hd, aim_n, aim_e) -> tuple[float, float]:
        """Controls that point the next step's heading from the end of this step at the
        aim point (given at the end of this step); wings level within the capture radius."""
        n1, e1 = self.ahead(n, e, v, hd)
        dist = math.hypot(aim_n - n1, aim_e - e1)
        accel = self.speed_accel(v, dist)
        if dist <= self.capture_m:
            return accel, 0.0                     # over the aim point: wings level
        if self.wind == (0.0, 0.0):
            return accel, self.steer(hd, math.atan2(aim_e - e1, aim_n - n1), v)
        g = ((aim_n - n1) / dist, (aim_e - e1) / dist)
        return accel, self.steer(hd, air_heading(g, (-self.wind[0], -self.wind[1]), v), v)


def air_heading(g_ne: tuple[float, float], u_ne: tuple[float, float], speed_m_s: float) -> float:
    """The air heading of ``a = u + s g``, ``|a| = V``: the ground velocity ``a + w`` then
    runs along the unit ``g`` relative to an aim moving at ``v_c`` (``u = v_c - w``);
    ``s = -g.u + sqrt((g.u)^2 - |u|^2 + V^2)`` (0 under the root when the aim outruns V)."""
    (gn, ge), (un, ue) = g_ne, u_ne
    gu = gn * un + ge * ue
    s = -gu + math.sqrt(max(0.0, gu * gu - (un * un + ue * ue) + speed_m_s**2))
    return math.atan2(ue + s * ge, un + s * gn)


def _centroid(belief: Belief, t_s: float) -> tuple[float, float, float, float]:
    """Centroid (north_m, east_m) of the tracks' nominal positions at ``t_s`` and mean velocity."""
    mu = belief.track_means
    pos = mu[:, :2] + t_s * mu[:, 2:]
    c = pos.mean(axis=0)
    vel = mu[:, 2:].mean(axis=0)
    return float(c[0]), float(c[1]), float(vel[0]), float(vel[1])


class LeadPursuitPlanner(_Law):
    """Steer toward the tracks' centroid predicted ``LEAD_S`` ahead."""

    name = "lead_pursuit"

    def __init__(self, model: CostModel, lead_s: float = LEAD_S):
        super().__init__(model)
        self.lead_s = lead_s

    def control(self, belief, t_s, n, e, v, hd):
        cn, ce, _, _ = _centroid(belief, t_s + self.model.step_s + self.lead_s)
        return self.toward(n, e, v, hd, cn, ce)


class GreedyWorstTrackPlanner(_Law):
    """Fly toward the estimate of the track with the largest position-covariance trace."""

    name = "greedy_worst"

    def plan(self, belief: Belief, warm_start: np.ndarray | None = None) -> PlanResult:
        covs = belief.track_covs
        self._target = int(np.argmax(covs[:, 0, 0] + covs[:, 1, 1]))   # Tr P_pos, worst
        return super().plan(belief, warm_start)

    def control(self, belief, t_s, n, e, v, hd):
        mu = belief.track_means[self._target]
        t1 = t_s + self.model.step_s                       # at the end of this step
        return self.toward(n, e, v, hd, mu[0] + t1 * mu[2], mu[1] + t1 * mu[3])


class VectorFieldOrbitPlanner(_Law):
    """Lawrence's Lyapunov vector field to a clockwise standoff circle about the centroid."""

    name = "vector_field"

    def __init__(self, model: CostModel, radius_m: float | None = None):
        super().__init__(model)
        self.radius_m = radius_m or standoff_radius_m(self.alt_m, self.min_v)

    def field(self, rel_n: float, rel_e: float) -> tuple[float, float]:
        """Unit direction of the field at the relative position (UAV minus centre).

        Lawrence: ``v = -v0 / (r (r^2 + R^2)) [x (r^2 - R^2) + y 2 r R,
        y (r^2 - R^2) - x 2 r R]``, converging to the circle of radius R, clockwise seen
        from above in NED (north, east)."""
        r = math.hypot(rel_n, rel_e)
        if r < 1e-9:
            return 1.0, 0.0
        rr = self.radius_m
        fn = -(rel_n * (r * r - rr * rr) + rel_e * 2.0 * r * rr)
        fe = -(rel_e * (r * r - rr * rr) - rel_n * 2.0 * r * rr)
        norm = math.hypot(fn, fe)
        return fn / norm, fe / norm

    def desired_heading(self, belief, t_s, n, e, speed_m_s) -> float:
        """Ground heading of the field at (n, e) at time ``t_s``, the centre's motion added:
        ground velocity = v_c + s g with |.| = V, s = -g.v_c + sqrt((g.v_c)^2 - |v_c|^2 + V^2)."""
        cn, ce, vn, ve = _centroid(belief, t_s)
        return air_heading(self.field(n - cn, e - ce), (vn - self.wind[0], ve - self.wind[1]),
                           speed_m_s)

    def control(self, belief, t_s, n, e, v, hd):
        # the heading decided now is flown over the next step, from where this one ends:
        # take the field at that step's midpoint (one predictor pass), so that the polygon
        # of 2 s chords stays on the circle instead of drifting outside it
        t = self.model.step_s
        cn, ce, _, _ = _centroid(belief, t_s)
        dist = math.hypot(n - cn, e - ce) - self.radius_m
        accel = self.speed_accel(v, dist)
        v1 = min(self.max_v, max(self.min_v, v + min(self.model.max_accel,
                                                      max(-self.model.max_accel, accel)) * t))
        n1, e1 = self.ahead(n, e, v, hd)
        psi = self.desired_heading(belief, t_s + t, n1, e1, v1)
        n_mid = n1 + 0.5 * v1 * t * math.cos(psi)
        e_mid = e1 + 0.5 * v1 * t * math.sin(psi)
        psi = self.desired_heading(belief, t_s + 1.5 * t, n_mid, e_mid, v1)
        return accel, self.steer(hd, psi, v)


class StraightLevelPlanner(_Law):
    """Wings level at the minimum speed: decelerate at the limit, then hold."""

    name = "straight_level"

    def control(self, belief, t_s, n, e, v, hd):
        return -self.model.max_accel, 0.0


BASELINES = {
    "lead_pursuit": LeadPursuitPlanner,
    "vector_field": VectorFieldOrbitPlanner,
    "greedy_worst": GreedyWorstTrackPlanner,
    "straight_level": StraightLevelPlanner,
}
