"""guidance.speed_height: limits, signs, stall guard, anti-windup, and a closed-loop oracle.

The oracle is a point-mass longitudinal model written here (not the controller's own
equations): thrust acceleration that falls with speed, drag ~ V^2 plus induced drag ~ n^2/V^2,
gravity along the flight path, a flight path that lags the pitch minus the angle of attack
the lift needs (which grows with the load factor and 1/V^2), and first-order attitude and
thrust lags. Numbers are SIH-airplane-like: level trim ~0.6 throttle at 12 m/s.
"""

from __future__ import annotations

import math
import random

import pytest

from guidance.speed_height import GRAVITY_M_S2, SpeedHeightController, SpeedHeightGains

pytestmark = pytest.mark.unit
G = GRAVITY_M_S2


def fly(steps_s, *, v0=12.0, h0=200.0, gains=None, seed=0):
    """Closed loop over segments (duration_s, airspeed_cmd, altitude_cmd, bank_deg[, engine]).

    bank None = reversals of +-30 deg every 5 s; engine scales the thrust (default 1).
    Returns samples (t, V, h, pitch_cmd, thrust_cmd).
    """
    rng = random.Random(seed)
    ctl = SpeedHeightController(gains or SpeedHeightGains())
    v, h, gam, theta, thr = v0, h0, 0.0, 0.0, 0.6
    pitch_cmd, thrust_cmd = 0.0, 0.6
    dt, ctl_every, k, t, out = 0.02, 5, 0, 0.0, []
    for dur, v_cmd, h_cmd, bank_deg, *engine in steps_s:
        thrust_scale = engine[0] if engine else 1.0
        for _ in range(int(round(dur / dt))):
            bank = math.radians(bank_deg if bank_deg is not None
                                else (30.0 if int(t / 5.0) % 2 else -30.0))
            n = 1.0 / math.cos(bank)
            if k % ctl_every == 0:                       # 10 Hz controller, noisy sensors
                pitch_cmd, thrust_cmd = ctl.step(dt * ctl_every, v + rng.gauss(0, 0.1),
                                                 h + rng.gauss(0, 0.2),
                                                 v * math.sin(gam) + rng.gauss(0, 0.1),
                                                 bank, v_cmd, h_cmd)
            theta += dt / 0.3 * (pitch_cmd - theta)      # autopilot pitch lag
            thr += dt / 0.2 * (thrust_cmd - thr)         # motor lag
            alpha_req = 0.03 * n * (12.0 / v) ** 2       # AoA for lift n m g
            gam += dt / 0.6 * (theta - alpha_req - gam)
            a_thrust = thrust_scale * 20.0 * thr * max(1.0 - v / 20.0, 0.0)   # T/m falls with V
            drag = 0.032 * v * v + 60.0 * n * n / (v * v)                     # parasitic + induced
            v += dt * (a_thrust - drag - G * math.sin(gam))
            h += dt * v * math.sin(gam)
            t += dt
            k += 1
            out.append((t, v, h, pitch_cmd, thrust_cmd))
    return out


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match="pitch_min_rad"):
        SpeedHeightGains(pitch_min_rad=0.1)
    with pytest.raises(ValueError, match="thrust"):
        SpeedHeightGains(thrust_trim_norm=1.2)
    with pytest.raises(ValueError, match="height_gain_1_s"):
        SpeedHeightGains(height_gain_1_s=0.0)
    with pytest.raises(ValueError, match="pitch_p"):
        SpeedHeightGains(pitch_p=-1.0)
    with pytest.raises(ValueError, match="finite"):
        SpeedHeightGains(climb_max_m_s=float("nan"))
    with pytest.raises(ValueError, match="dt_s"):
        SpeedHeightController().step(0.0, 12, 200, 0, 0, 12, 200)


def test_limits_hold_for_random_inputs():
    gains = SpeedHeightGains(thrust_min_norm=0.1, thrust_max_norm=0.9)
    ctl = SpeedHeightController(gains)
    rng = random.Random(3)
    for _ in range(3000):
        pitch, thrust = ctl.step(rng.uniform(0.01, 1.0), rng.uniform(0.0, 40.0),
                                 rng.uniform(-100, 800), rng.uniform(-20, 20),
                                 rng.uniform(-1.5, 1.5), rng.uniform(0.0, 30.0),
                                 rng.uniform(0, 600))
        assert gains.pitch_min_rad <= pitch <= gains.pitch_max_rad
        assert 0.1 <= thrust <= 0.9
        assert abs(ctl.thrust_i_norm) <= gains.thrust_i_max_norm
        assert abs(ctl.pitch_i_rad) <= gains.pitch_i_max_rad


def _first(**kw):
    args = dict(dt_s=0.1, airspeed_m_s=12.0, altitude_m=200.0, climb_rate_m_s=0.0, bank_rad=0.0,
                airspeed_cmd_m_s=12.0, altitude_cmd_m=200.0) | kw
    return SpeedHeightController().step(**args)


def test_response_signs():
    p0, t0 = _first()
    p_low, t_low = _first(altitude_m=180.0)          # below the command: nose up, more power
    assert p_low > p0 + math.radians(2) and t_low > t0 + 0.02
    p_high, t_high = _first(altitude_m=220.0)
    assert p_high < p0 - math.radians(2) and t_high < t0 - 0.02
    _, t_slow = _first(airspeed_m_s=10.5)            # slow: more power, nose not up
    p_slow, _ = _first(airspeed_m_s=10.5)
    assert t_slow > t0 + 0.02 and p_slow <= p0
    _, t_fast = _first(airspeed_m_s=14.0)
    assert t_fast < t0 - 0.02
    _, t_turn = _first(bank_rad=math.radians(30))    # a turn needs more power
    assert t_turn > t0


def test_stall_guard_lowers_the_nose_and_adds_power():
    g = SpeedHeightGains()
    # far below the commanded altitude the height loop wants the nose up ...
    p_ok, _ = _first(altitude_m=100.0, airspeed_m_s=12.0)
    assert p_ok > math.radians(5)
    # ... but at the minimum airspeed the guard overrides it
    p_slow, t_slow = _first(altitude_m=100.0, airspeed_m_s=g.airspeed_min_m_s)
    assert p_slow <= g.stall_pitch_rad + 1e-9
    assert t_slow == pytest.approx(g.thrust_max_norm)
    p_mid, _ = _first(altitude_m=100.0, airspeed_m_s=g.airspeed_min_m_s + g.stall_margin_m_s / 2)
    assert p_slow <= p_mid < p_ok
    # far above the command the height loop wants less power: the guard still gives full power
    _, t_high_ok = _first(altitude_m=300.0, airspeed_m_s=12.0)
    _, t_high_slow = _first(altitude_m=300.0, airspeed_m_s=g.airspeed_min_m_s)
    assert t_high_ok < 0.8 and t_high_slow == pytest.approx(g.thrust_max_norm)
    # an airspeed command below the guard is raised to V_min + margin
    v_floor = g.airspeed_min_m_s + g.stall_margin_m_s
    _, t_cmd_low = _first(airspeed_cmd_m_s=5.0, airspeed_m_s=v_floor)
    _, t_cmd_ok = _first(airspeed_cmd_m_s=v_floor, airspeed_m_s=v_floor)
    assert t_cmd_low == pytest.approx(t_cmd_ok)


def test_reset_forgets_state():
    ctl = SpeedHeightController()
    for _ in range(100):
        ctl.step(0.1, 11.5, 197.0, 0.0, 0.0, 12.0, 200.0)
    assert ctl.thrust_i_norm != 0.0 and ctl.pitch_i_rad != 0.0
    ctl.reset()
    assert (ctl.thrust_i_norm, ctl.pitch_i_rad, ctl.speed_rate_m_s2) == (0.0, 0.0, 0.0)
    assert ctl.last_airspeed_m_s is None


def _settle_time(samples, index, target, tol, t_from):
    """Last time after t_from at which the sample was outside target +- tol (0 if never)."""
    last = t_from
    for s in samples:
        if s[0] >= t_from and abs(s[index] - target) > tol:
            last = s[0]
    return last - t_from


def test_closed_loop_holds_level_turns():
    out = fly([(60.0, 12.0, 200.0, 0.0), (120.0, 12.0, 200.0, None)])
    late = [s for s in out if s[0] > 30.0]
    assert max(abs(s[2] - 200.0) for s in late) < 3.0
    assert max(abs(s[1] - 12.0) for s in late) < 1.0


def test_closed_loop_altitude_step_20_m():
    out = fly([(30.0, 12.0, 200.0, 0.0), (60.0, 12.0, 220.0, None)])
    after = [s for s in out if s[0] > 30.0]
    assert max(s[2] for s in after) < 223.0                      # overshoot < 3 m
    assert _settle_time(out, 2, 220.0, 2.0, 30.0) < 25.0         # within 2 m in 25 s
    assert min(s[1] for s in after) > 10.0                       # speed never near the guard


def test_closed_loop_speed_step_3_m_s():
    out = fly([(30.0, 10.0, 200.0, 0.0), (60.0, 13.0, 200.0, 0.0)], v0=10.0)
    after = [s for s in out if s[0] > 30.0]
    assert max(s[1] for s in after) < 13.8                       # overshoot < 0.8 m/s
    assert _settle_time(out, 1, 13.0, 0.5, 30.0) < 20.0          # within 0.5 m/s in 20 s
    assert max(abs(s[2] - 200.0) for s in after) < 5.0           # height held meanwhile


def test_saturated_outputs_stop_their_integrators():
    # 30 s far below the command on an aircraft that does not climb: pitch and thrust pin at
    # their limits. Integrator bounds opened so that only the conditional anti-windup acts.
    ctl = SpeedHeightController(SpeedHeightGains(thrust_i_max_norm=10.0, pitch_i_max_rad=10.0))
    for _ in range(300):
        pitch, thrust = ctl.step(0.1, 12.0, 100.0, 0.0, 0.0, 12.0, 200.0)
    assert pitch == pytest.approx(ctl.gains.pitch_max_rad) and thrust == pytest.approx(1.0)
    p0, t0 = _first()                                # the same state at zero error, fresh
    p1, t1 = ctl.step(0.1, 12.0, 200.0, 0.0, 0.0, 12.0, 200.0)
    assert abs(p1 - p0) < math.radians(4.0) and abs(t1 - t0) < 0.1


def test_long_thrust_saturation_leaves_no_big_overshoot():
    # a 60 m climb on a weak engine (50 %) pins the throttle for 60 s; then the engine recovers.
    # The integrator bounds are opened so that only the conditional anti-windup acts.
    gains = SpeedHeightGains(thrust_i_max_norm=10.0, pitch_i_max_rad=10.0)
    out = fly([(20.0, 12.0, 200.0, 0.0), (60.0, 12.0, 260.0, 0.0, 0.5),
               (80.0, 12.0, 260.0, 0.0)], gains=gains)
    pinned = [s for s in out if 20.0 < s[0] < 80.0 and s[4] >= 0.999]
    assert len(pinned) * 0.02 > 40.0                             # saturated > 40 s
    after = [s for s in out if s[0] > 80.0]
    assert max(s[2] for s in after) < 264.0                      # overshoot < 4 m
    assert max(s[1] for s in after) < 13.5                       # no energy dump into speed
    assert abs(out[-1][2] - 260.0) < 2.0 and abs(out[-1][1] - 12.0) < 0.5
