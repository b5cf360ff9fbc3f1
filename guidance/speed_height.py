"""Speed and height hold for attitude-setpoint flight: a small total-energy (TECS-like) controller.

PX4 fixed-wing OFFBOARD with SET_ATTITUDE_TARGET (type_mask 7) takes pitch and thrust as they
are: no PX4 loop holds airspeed or altitude. The daemon plans only the bank angle; this module
turns (airspeed, altitude, climb rate, bank) and the commands into (pitch, thrust). Pure: no I/O,
no clock; the caller passes ``dt_s``. All energy rates are specific and divided by ``g V``, so
they read as flight-path angles [rad] (Lambregts' total energy control)::

    hdot_sp = clip(k_h (h_cmd - h), -sink_max, climb_max)          height loop      [m/s]
    V_sp    = max(V_cmd, V_min + margin)                            stall guard      [m/s]
    Vdot_sp = clip(k_V (V_sp - V), -a_max, a_max)                   speed loop       [m/s^2]
    gamma   = hdot / V,   gamma_sp = hdot_sp / V                    flight path      [rad]
    e_T = (gamma_sp + Vdot_sp/g) - (gamma + Vdot/g)                 total energy rate error
    e_B = (gamma_sp - Vdot_sp/g) - (gamma - Vdot/g)                 energy balance rate error
    n   = 1 / cos(bank)                                             load factor
    thrust = T_trim + T_V (V_sp - V_trim) + T_n (n - 1) + K_T (gamma_sp + Vdot_sp/g)
             + K_TP e_T + I_T,            I_T' = K_TI e_T           (clipped to [T_min, T_max])
    pitch  = theta_trim + theta_n (n - 1) + gamma_sp + K_BP e_B + I_B,  I_B' = K_BI e_B
             (clipped to [theta_min, theta_max])

``Vdot`` is the first-order low-passed difference of the airspeed samples. Anti-windup: an
integrator stops growing in the direction its output is saturated in, and is clipped to its own
bound. Stall guard: with ``s = clip((V_min + margin - V) / margin, 0, 1)`` the pitch ceiling
drops from ``theta_max`` to ``stall_pitch_rad`` and the thrust floor rises from ``T_min`` to
``T_min + s (T_max - T_min)``, so a slow aircraft lowers its nose and adds power; ``V_sp`` never
goes below ``V_min + margin``.
Defaults are tuned on the PX4 SIH airplane (airframe 10041, 0.3 kg, 6 N static thrust): it
flies level at 10-13 m/s (full throttle holds only about 13.5 m/s), so V_trim is 12 m/s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True)
class SpeedHeightGains:
    """Every gain and limit of :class:`SpeedHeightController` (units in the names)."""

    height_gain_1_s: float = 0.25            # k_h: height error -> climb rate
    climb_max_m_s: float = 3.0
    sink_max_m_s: float = 3.0
    speed_gain_1_s: float = 0.4              # k_V: speed error -> acceleration
    accel_max_m_s2: float = 1.0
    thrust_trim_norm: float = 0.78           # T_trim: level throttle at airspeed_trim_m_s
    airspeed_trim_m_s: float = 12.0
    thrust_per_speed_s_m: float = 0.04       # T_V: trim throttle slope with speed
    thrust_turn_norm: float = 0.3            # T_n: added throttle per unit of (n - 1)
    thrust_ff_per_rad: float = 0.5           # K_T: ~ m g / T_max
    thrust_p_per_rad: float = 0.5            # K_TP
    thrust_i_per_rad_s: float = 0.2          # K_TI
    thrust_i_max_norm: float = 0.4
    thrust_min_norm: float = 0.0
    thrust_max_norm: float = 1.0
    pitch_trim_rad: float = -0.025           # theta_trim: level pitch at airspeed_trim_m_s
    pitch_turn_rad: float = 0.02             # theta_n: added pitch per unit of (n - 1)
    pitch_p: float = 0.3                     # K_BP [rad/rad]
    pitch_i_1_s: float = 0.15                # K_BI
    pitch_i_max_rad: float = 0.3
    pitch_min_rad: float = math.radians(-20.0)
    pitch_max_rad: float = math.radians(20.0)
    airspeed_min_m_s: float = 7.0            # V_min: stall speed (SIH FW_AIRSPD_STALL)
    stall_margin_m_s: float = 3.0            # guard acts below V_min + margin (FW_AIRSPD_MIN)
    stall_pitch_rad: float = math.radians(-5.0)
    speed_rate_tau_s: float = 0.8            # low-pass time constant of Vdot

    def __post_init__(self):
        for f in fields(self):
            if not math.isfinite(getattr(self, f.name)):
                raise ValueError(f"{f.name} must be finite, got {getattr(self, f.name)}")
        positive = ("height_gain_1_s", "climb_max_m_s", "sink_max_m_s", "speed_gain_1_s",
                    "accel_max_m_s2", "airspeed_trim_m_s", "airspeed_min_m_s",
                    "stall_margin_m_s", "speed_rate_tau_s")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("thrust_ff_per_rad", "thrust_p_per_rad", "thrust_i_per_rad_s",
                     "thrust_i_max_norm", "pitch_p", "pitch_i_1_s", "pitch_i_max_rad",
                     "thrust_turn_norm"):
            if getattr(self, name) < 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not 0.0 <= self.thrust_min_norm <= self.thrust_trim_norm <= self.thrust_max_norm <= 1.0:
            raise ValueError("thrusts must satisfy 0 <= thrust_min_norm <= thrust_trim_norm <= "
                             f"thrust_max_norm <= 1, got {self.thrust_min_norm}, "
                             f"{self.thrust_trim_norm}, {self.thrust_max_norm}")
        if not self.pitch_min_rad <= self.stall_pitch_rad <= self.pitch_max_rad:
            raise ValueError("pitches must satisfy pitch_min_rad <= stall_pitch_rad <= "
                             f"pitch_max_rad, got {self.pitch_min_rad}, {self.stall_pitch_rad}, "
                             f"{self.pitch_max_rad}")
        if not self.pitch_min_rad < 0.0 < self.pitch_max_rad:
            raise ValueError(f"need pitch_min_rad < 0 < pitch_max_rad, got {self.pitch_min_rad}, "
                             f"{self.pitch_max_rad}")


def _clip(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


@dataclass
class SpeedHeightController:
    """Pitch and thrust from airspeed and height errors; see the module docstring."""

    gains: SpeedHeightGains = field(default_factory=SpeedHeightGains)
    thrust_i_norm: float = 0.0
    pitch_i_rad: float = 0.0
    speed_rate_m_s2: float = 0.0
    last_airspeed_m_s: float | None = None

    def reset(self):
        """Forget the integrators and the speed-rate filter (call on entering the mode)."""
        self.thrust_i_norm = self.pitch_i_rad = self.speed_rate_m_s2 = 0.0
        self.last_airspeed_m_s = None

    def step_on(self, vehicle, t_s: float, dt_s: float, bank_cmd_rad: float,
                airspeed_cmd_m_s: float, altitude_cmd_m: float):
        """``step`` on what ``vehicle`` (a ``guidance.vehicle_state.VehicleState``) measures at
        ``t_s``: (None, None) without a fresh airspeed (or ground speed) and height; the
        commanded bank stands in for a stale roll, no climb rate for zero."""
        v = vehicle
        airspeed, height, climb, roll = (v.airspeed_or_ground_m_s(t_s), v.height_m(t_s),
                                         v.climb_m_s(t_s), v.roll_rad(t_s))
        if airspeed is None or height is None:
            return None, None
        return self.step(dt_s, airspeed, height, climb or 0.0,
                         bank_cmd_rad if roll is None else roll, airspeed_cmd_m_s, altitude_cmd_m)

    def step(self, dt_s, airspeed_m_s, altitude_m, climb_rate_m_s, bank_rad, airspeed_cmd_m_s,
             altitude_cmd_m) -> tuple[float, float]:
        """One control step of ``dt_s`` seconds; returns ``(pitch_rad, thrust_norm)``."""
        g = self.gains
        if not dt_s > 0.0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        v_m_s = max(airspeed_m_s, 1.0)                                   # V, floored for 1/V
        if self.last_airspeed_m_s is not None:                           # Vdot: low-passed dV/dt
            alpha = 1.0 - math.exp(-dt_s / g.speed_rate_tau_s)
            raw_m_s2 = (airspeed_m_s - self.last_airspeed_m_s) / dt_s
            self.speed_rate_m_s2 += alpha * (raw_m_s2 - self.speed_rate_m_s2)
        self.last_airspeed_m_s = airspeed_m_s
        v_floor_m_s = g.airspeed_min_m_s + g.stall_margin_m_s
        v_sp_m_s = max(airspeed_cmd_m_s, v_floor_m_s)                    # V_sp >= V_min + margin
        hdot_sp_m_s = _clip(g.height_gain_1_s * (altitude_cmd_m - altitude_m),
                            -g.sink_max_m_s, g.climb_max_m_s)
        vdot_sp_m_s2 = _clip(g.speed_gain_1_s * (v_sp_m_s - airspeed_m_s),
                             -g.accel_max_m_s2, g.accel_max_m_s2)
        gamma_sp_rad = hdot_sp_m_s / v_m_s                              # gamma_sp = hdot_sp / V
        gamma_rad = climb_rate_m_s / v_m_s                              # gamma = hdot / V
        acc_sp_rad = vdot_sp_m_s2 / GRAVITY_M_S2                        # Vdot_sp / g
        acc_rad = self.speed_rate_m_s2 / GRAVITY_M_S2                   # Vdot / g
        e_total_rad = (gamma_sp_rad + acc_sp_rad) - (gamma_rad + acc_rad)     # e_T
        e_balance_rad = (gamma_sp_rad - acc_sp_rad) - (gamma_rad - acc_rad)   # e_B
        load_excess = 1.0 / max(math.cos(bank_rad), 0.5) - 1.0          # n - 1, n <= 2
        stall = _clip((v_floor_m_s - airspeed_m_s) / g.stall_margin_m_s, 0.0, 1.0)   # s
        thrust_lo = g.thrust_min_norm + stall * (g.thrust_max_norm - g.thrust_min_norm)
        pitch_hi = g.pitch_max_rad + stall * (g.stall_pitch_rad - g.pitch_max_rad)
        thrust_ff = (g.thrust_trim_norm                                  # T_trim
                     + g.thrust_per_speed_s_m * (v_sp_m_s - g.airspeed_trim_m_s)   # + T_V dV
                     + g.thrust_turn_norm * load_excess                  # + T_n (n - 1)
                     + g.thrust_ff_per_rad * (gamma_sp_rad + acc_sp_rad))   # + K_T E_T_sp
        pitch_ff = g.pitch_trim_rad + g.pitch_turn_rad * load_excess + gamma_sp_rad
        thrust_raw = thrust_ff + g.thrust_p_per_rad * e_total_rad + self.thrust_i_norm
        pitch_raw = pitch_ff + g.pitch_p * e_balance_rad + self.pitch_i_rad
        # anti-windup: integrate unless the output is saturated in the error's direction
        if not ((thrust_raw >= g.thrust_max_norm and e_total_rad > 0.0)
                or (thrust_raw <= thrust_lo and e_total_rad < 0.0)):
            self.thrust_i_norm = _clip(self.thrust_i_norm + g.thrust_i_per_rad_s * e_total_rad
                                       * dt_s, -g.thrust_i_max_norm, g.thrust_i_max_norm)
        if not ((pitch_raw >= pitch_hi and e_balance_rad > 0.0)
                or (pitch_raw <= g.pitch_min_rad and e_balance_rad < 0.0)):
            self.pitch_i_rad = _clip(self.pitch_i_rad + g.pitch_i_1_s * e_balance_rad * dt_s,
                                     -g.pitch_i_max_rad, g.pitch_i_max_rad)
        pitch_rad = _clip(pitch_raw, g.pitch_min_rad, pitch_hi)
        thrust_norm = _clip(thrust_raw, thrust_lo, g.thrust_max_norm)
        return pitch_rad, thrust_norm
