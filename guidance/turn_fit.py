"""The aircraft's measured turn response: how much of each planned turn it flies.

The planner's kinematics (paper equation 1) turn the heading at ``g tan(phi) / V`` for the
commanded bank, a coordinated turn with the bank reached at once. A real autopilot may fly
less: ArduPlane's SITL plane in GUIDED, rolled by SET_ATTITUDE_TARGET, turns its course by
0.60-0.65 of each planned turn (10 seeds; tests and README), and not from its roll's lag (a
first-order lag of 0.3-0.9 s in the model leaves the ratio at 0.66-0.68): it flies about 22
deg for 25 commanded and turns slower than ``g tan(phi) / V`` at that. The daemon measures the
ratio k in flight, records it (``turn_fit`` in its summary), and with
``daemon.turn_rate_factor: fit`` plans with ``theta' = theta + k g dt tan(phi) / V``
(``guidance.models.uav_step``); the default, 1, plans the paper's turn. Planning with the fit
is not the default because it did not track better: on ArduPlane the fit then fell to 0.50
(sustained 25 deg turns fly less than the reversals of k = 1 plans) and the mean error of two
seeds was 22 m against 19 m. The measurement:

- at each plan, the interval since the previous plan (one replanning period, flown under that
  plan's commands throughout) gives one sample: the course the vehicle flew, ``flown =
  wrap(course_1 - course_0)`` (its position's course, the planner's heading state), and the
  turn the previous plan's banks make at k = 1, ``model = sum_j g T tan(phi_j) / V_j`` over
  its steps in the interval (``V_j`` its planned airspeeds);
- only intervals that turn (``|model| >= MIN_TURN_RATE_RAD_S`` times their length);
- k is the least-squares slope through the origin, ``sum(flown model) / sum(model^2)``, with
  the sums forgetting at ``MEMORY_S`` (120 s) of vehicle time, so an airframe that changes is
  followed within minutes;
- ``TurnFit.factor`` is None until ``MIN_TURNING_S`` (20 s) of turning intervals is in, then
  k clipped to ``BOUNDS`` (0.3, 1.5): outside them the measurement is wrong, not the airframe.

The ratio is of the closed loop (autopilot and airframe), which is what a plan's commands
meet: the roll's lag and overshoot are in it, as is a skid; it depends on what is commanded,
so a single k is a summary, not a model of the airframe. In wind the course turns faster
downwind than upwind; over whole turns that averages out, as it does in the planner's still-air
model that this k serves. Pure: plans and courses in, a number out; no clock, no I/O.
"""

from __future__ import annotations

import math

from guidance.models.kinematics import GRAVITY_M_S2

MIN_TURN_RATE_RAD_S = 0.05      # a 15 deg bank at 50 m/s
MEMORY_S = 120.0
MIN_TURNING_S = 20.0
BOUNDS = (0.3, 1.5)


class TurnFit:
    """k in ``flown = k model``, from (flown_rad, model_rad, dt_s) intervals."""

    def __init__(self):
        self._s_fm = 0.0            # sum flown model, forgetting
        self._s_mm = 0.0            # sum model^2, forgetting
        self._turning_s = 0.0       # seconds of turning intervals, forgetting
        self.intervals = 0          # intervals used, for the record

    def add(self, flown_rad: float, model_rad: float, dt_s: float) -> None:
        """One interval of ``dt_s``: the course flown and the model's turn at k = 1."""
        if not dt_s > 0.0 or abs(model_rad) < MIN_TURN_RATE_RAD_S * dt_s:
            return
        keep = math.exp(-dt_s / MEMORY_S)                   # older intervals count less
        self._s_fm = keep * self._s_fm + flown_rad * model_rad
        self._s_mm = keep * self._s_mm + model_rad * model_rad
        self._turning_s = keep * self._turning_s + dt_s
        self.intervals += 1

    @property
    def raw(self) -> float | None:
        """The unclipped slope, or None before any turning interval."""
        return self._s_fm / self._s_mm if self._s_mm > 0.0 else None

    @property
    def factor(self) -> float | None:
        """k once ``MIN_TURNING_S`` of turning is in the sums, clipped to ``BOUNDS``."""
        if self._turning_s < MIN_TURNING_S or self.raw is None:
            return None
        return min(max(self.raw, BOUNDS[0]), BOUNDS[1])

    @property
    def turning_s(self) -> float:
        return self._turning_s


def planned_turn_rad(plan, until_s: float, step_s: float) -> float | None:
    """The course change that ``plan``'s banks make at k = 1 from its instant to ``until_s``
    (whole planner steps of ``step_s`` only; None otherwise): ``sum_j g T tan(phi_j) / V_j``
    with ``V_j`` the plan's airspeed at the start of step j (its trajectory, (H + 1, 4))."""
    steps = (until_s - plan.t_s) / step_s
    n = int(round(steps))
    if abs(steps - n) > 1e-6 or not 1 <= n <= len(plan.controls):
        return None
    traj = plan.result.trajectory
    return sum(GRAVITY_M_S2 * step_s * math.tan(plan.controls[j][1]) / traj[j][2]
               for j in range(n))


class PlanTurn:
    """The daemon's k: the ``daemon.turn_rate_factor`` number, or with "fit" the ``TurnFit`` of
    the intervals between its plans (1 until it has enough turning)."""

    def __init__(self, setting: float | str, step_s: float):
        self.setting = setting
        self.step_s = step_s
        self.fit = TurnFit()
        self._flown_from: float | None = None     # the last plan's instant, if commanded
        self._course_rad = 0.0                    # the course then (read once it is set)

    def factor_at(self, prev_plan, t_s: float, course_rad: float, commanding: bool) -> float:
        """The k for the plan at ``t_s``, the vehicle's course then given; the interval since
        ``prev_plan`` is fitted first if its commands were flown throughout (``commanding``
        at both plans)."""
        if commanding and prev_plan is not None and self._flown_from == prev_plan.t_s:
            model = planned_turn_rad(prev_plan, t_s, self.step_s)
            if model is not None:
                self.fit.add(math.remainder(course_rad - self._course_rad, 2.0 * math.pi),
                             model, t_s - prev_plan.t_s)
        self._flown_from = t_s if commanding else None
        self._course_rad = course_rad
        if self.setting != "fit":
            return float(self.setting)
        return self.fit.factor or 1.0

    def snapshot(self) -> dict:
        return {"setting": self.setting, "factor": self.fit.factor, "raw": self.fit.raw,
                "turning_s": self.fit.turning_s, "intervals": self.fit.intervals}
