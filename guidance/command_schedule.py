"""When the daemon's setpoints and commands fall due, in vehicle time: no I/O, no clock.

The setpoint stream runs on a grid of ``period_s`` (10 Hz) anchored at each plan's instant:

- a new plan's first setpoint goes out at once, stamped with its instant, or with the vehicle
  time it is ready at if that is later (``after_plan``); the grid then resumes at the first
  tick of the plan's grid after that moment. If the tick of the slot it is ready in already
  went out (the last plan's setpoints went on while this one was made on the daemon's
  planning thread), the first setpoint stands for the slot's next tick and the grid resumes
  one tick later: one setpoint a tick, still;
- after that, the latest tick at or before now (``tick_due``): a late service sends one
  setpoint for the newest tick, never a burst of stale ones; a tick at or after the next
  plan's instant waits for that plan;
- with ``bank_slew_deg_s`` > 0 the commanded bank moves at most that fast between setpoints
  (``bank``), measured from the last setpoint that went out (``sent``);
- the speed and height commands (ArduPlane's MAV_CMD_GUIDED_CHANGE_SPEED / _ALTITUDE) go on
  the first setpoint in control, on a change of the planned speed, and every ``refresh_s``;
  ``forget`` (on entering the control mode, which forgets them) makes both due again.
"""

from __future__ import annotations

import math

EPS_S = 1e-9


class CommandSchedule:
    def __init__(self, period_s: float, *, bank_slew_deg_s: float = 0.0,
                 refresh_s: float = 10.0):
        if not period_s > 0 or bank_slew_deg_s < 0 or not refresh_s > 0:
            raise ValueError("period_s and refresh_s must be > 0 and bank_slew_deg_s >= 0, "
                             f"got {period_s}, {refresh_s}, {bank_slew_deg_s}")
        self.period_s = period_s
        self.bank_slew_rad_s = math.radians(bank_slew_deg_s)
        self.refresh_s = refresh_s
        self.next_s: float | None = None          # the next tick; None before the start
        self.last_s: float | None = None          # the last setpoint that went out
        self.last_bank_rad: float | None = None
        self._speed_sent: tuple[float, float] | None = None      # (t_s, m/s)
        self._height_sent_s: float | None = None

    # ---- the setpoint grid --------------------------------------------------------------
    def start(self, t_s: float) -> None:
        """The mission (re)starts at ``t_s``: the first tick is then."""
        self.next_s = t_s

    def after_plan(self, t_plan_s: float, now_s: float) -> float:
        """A plan for ``t_plan_s`` is ready at vehicle time ``now_s``: the tick its first
        setpoint goes out at; the grid goes on from the plan's instant."""
        first = max(t_plan_s, now_s)
        ticks = math.floor((first - t_plan_s) / self.period_s)        # the slot ``first`` is in
        if self.last_s is not None and self.last_s >= t_plan_s + self.period_s * ticks - EPS_S:
            ticks += 1.0            # that slot's tick went out (the last plan's): take the next
        self.next_s = t_plan_s + self.period_s * (ticks + 1.0)
        return first

    def tick_due(self, now_s: float, next_plan_s: float) -> float | None:
        """The latest tick at or before ``now_s``, unless none is due or it belongs to the
        next plan (at or after ``next_plan_s``); ``ticked`` moves the grid past it."""
        if self.next_s is None or now_s < self.next_s - EPS_S:
            return None
        tau = self.next_s + self.period_s * math.floor((now_s - self.next_s) / self.period_s
                                                       + EPS_S)
        return None if tau >= next_plan_s - EPS_S else tau

    def ticked(self, tau: float) -> None:
        self.next_s = tau + self.period_s

    # ---- the setpoint -------------------------------------------------------------------
    def bank(self, tau: float, bank_rad: float) -> float:
        """The bank to command at ``tau``: the plan's, slewed from the last one sent."""
        if self.bank_slew_rad_s <= 0 or self.last_bank_rad is None:
            return bank_rad
        dt = self.period_s if self.last_s is None else max(tau - self.last_s, 0.0)
        step = self.bank_slew_rad_s * dt
        return min(max(bank_rad, self.last_bank_rad - step), self.last_bank_rad + step)

    def loop_dt(self, tau: float) -> float:
        """The time step of a loop run once per setpoint: since the last one, in [1 ms, 1 s]."""
        return self.period_s if self.last_s is None else min(max(tau - self.last_s, 1e-3), 1.0)

    def sent(self, tau: float, bank_rad: float) -> None:
        """The setpoint for ``tau`` went out with ``bank_rad``."""
        self.last_s = tau
        self.last_bank_rad = bank_rad

    # ---- speed and height commands ------------------------------------------------------
    def speed_due(self, tau: float, airspeed_m_s: float) -> bool:
        """True if the speed command must go out now (then counted as sent)."""
        s = self._speed_sent
        if s is not None and s[1] == airspeed_m_s and tau - s[0] < self.refresh_s:
            return False
        self._speed_sent = (tau, airspeed_m_s)
        return True

    def height_due(self, tau: float) -> bool:
        """True if the height command must go out now (then counted as sent)."""
        if self._height_sent_s is not None and tau - self._height_sent_s < self.refresh_s:
            return False
        self._height_sent_s = tau
        return True

    def forget(self) -> None:
        """The vehicle forgot the speed and height commands: both are due again."""
        self._speed_sent = None
        self._height_sent_s = None
