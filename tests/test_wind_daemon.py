"""The daemon's wind (issue 11, item 2): WIND where the vehicle sends it, else the filtered
wind triangle (``guidance.wind_estimate``), and the air heading it plans from.

Oracles: the triangle of an exact flight in a steady wind is that wind; in a gusty one the
filter's error is that of a 20 s average of the gust (its closed-form spread); the daemon
flying the bundled vehicle in 8 m/s of wind over the loopback wire plans with the world's
wind, and its own triangle, computed from the telemetry it hears, agrees with the truth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge.fields import GeoOrigin
from guidance.config import with_overrides
from guidance.models.wind import GUST_TAU_S, gust_step, wind_ne_m_s
from guidance.sitl import default_config
from guidance.vehicle_state import UavSample, VehicleState
from guidance.wind_estimate import FRESH_S, SETTLE_S, TAU_S, WindEstimate
from tests.loopback_sitl import LoopbackSitl

pytestmark = pytest.mark.unit
W = wind_ne_m_s(8.0, math.radians(230.0))


def circle(seconds: float, rng=None, gust_sigma=0.0, dt=0.1, v=20.0):
    """(t, ground velocity, airspeed, yaw) of a 20 deg-bank circle in the wind W (+ gust)."""
    psi, gust, out = 0.3, np.zeros(2), []
    rate = 9.80665 * math.tan(math.radians(20.0)) / v
    for i in range(int(seconds / dt)):
        ground = v * np.array([math.cos(psi), math.sin(psi)]) + W + gust
        out.append((i * dt, ground, v, psi))
        psi += rate * dt
        if gust_sigma:
            gust = gust_step(gust, dt, gust_sigma, GUST_TAU_S, rng)
    return out


def test_the_triangle_of_an_exact_flight_is_the_wind():
    est = WindEstimate(use_triangle=True)
    for t, ground, v, psi in circle(5.0):
        est.add(t, ground, v, psi)
        assert est.wind_ne_m_s(t) == (None, None)            # not settled before 10 s
    for t, ground, v, psi in circle(60.0)[50:]:
        est.add(t, ground, v, psi)
    w, source = est.wind_ne_m_s(59.9)
    assert source == "estimate" and np.allclose(w, W, atol=1e-9)


def test_a_gusty_wind_is_averaged_within_the_gust_s_20_s_spread():
    """A first-order filter of time constant T over a Gauss-Markov gust of correlation time
    tau leaves a stationary error of variance sigma^2 tau / (tau + T) per axis."""
    rng = np.random.default_rng(3)
    sigma = 2.0
    est, errs = WindEstimate(use_triangle=True), []
    for t, ground, v, psi in circle(3000.0, rng, sigma):
        est.add(t, ground, v, psi)
        if t > 200.0:
            errs.append(est.wind_ne_m_s(t)[0] - W)
    sd = np.std(np.array(errs), axis=0)
    expect = sigma * math.sqrt(GUST_TAU_S / (GUST_TAU_S + TAU_S))
    assert np.all(np.abs(sd / expect - 1.0) < 0.35)        # 3000 s: about 60 gust times
    assert np.all(sd < sigma)                                # and below the raw gust


def test_the_wind_message_wins_while_fresh_and_a_gap_restarts_the_settling():
    est = WindEstimate(use_triangle=True)
    for t, ground, v, psi in circle(30.0):
        est.add(t, ground, v, psi)
    est.on_wind_message(30.0, from_deg=90.0, speed_m_s=5.0)
    w, source = est.wind_ne_m_s(30.0 + FRESH_S)
    assert source == "WIND" and np.allclose(w, [0.0, -5.0])  # from the east: blows west
    assert est.wind_ne_m_s(30.1 + FRESH_S)[1] == "estimate"
    est.add(40.0, np.array([20.0, 0.0]), 20.0, 0.0)          # 10 s without samples
    assert est.wind_ne_m_s(40.0) == (None, None)
    for k in range(1, int(SETTLE_S / 0.1) + 2):
        est.add(40.0 + 0.1 * k, np.array([20.0, 0.0]), 20.0, 0.0)
    assert est.wind_ne_m_s(51.2)[1] == "estimate"


def test_by_default_only_wind_is_planned_with_and_the_triangle_recorded():
    est = WindEstimate()
    for t, ground, v, psi in circle(30.0):
        est.add(t, ground, v, psi)
    assert est.wind_ne_m_s(30.0) == (None, None)
    assert np.allclose(est.estimate(), W, atol=1e-9)
    est.on_wind_message(30.0, from_deg=230.0, speed_m_s=8.0)
    assert est.wind_ne_m_s(30.0)[1] == "WIND"


def test_no_airspeed_or_yaw_no_sample():
    est = WindEstimate()
    for t, ground, _, psi in circle(30.0):
        est.add(t, ground, None, psi)
        est.add(t, ground, 20.0, None)
    assert est.samples == 0 and est.wind_ne_m_s(30.0) == (None, None)


def test_the_plan_starts_from_the_air_heading_in_wind_and_from_the_course_without():
    vs = VehicleState(GeoOrigin(0.0, 0.0, 0.0))
    psi = 0.5
    ground = 20.0 * np.array([math.cos(psi), math.sin(psi)]) + W
    sample = UavSample(100.0, 0.0, 0.0, 20.0, math.atan2(ground[1], ground[0]), tuple(ground))
    vs.wind.on_wind_message(99.5, 230.0, 8.0)
    uav, wind = vs.plan_input(sample, 100.0, wind_aware=True)
    assert uav[3] == pytest.approx(psi, abs=1e-9) and np.allclose(wind, W)
    uav, wind = vs.plan_input(sample, 100.0, wind_aware=False)
    assert uav[3] == sample.course_rad and wind is None


@pytest.mark.scenario
def test_over_the_wire_the_daemon_plans_in_the_worlds_wind_and_estimates_it():
    """120 s in 8 m/s from a random direction, the bundled vehicle over the loopback wire:
    every plan after the first WIND has the world's wind (float32 on the wire), and the
    daemon's own triangle, from the LOCAL_POSITION_NED, VFR_HUD and ATTITUDE it hears, is
    within 0.3 m/s of it."""
    cfg = with_overrides(default_config(), {"scenario.duration_s": 120.0,
                                            "scenario.wind_speed_m_s": 8.0,
                                            "scenario.wind_from_deg": "random"})
    with LoopbackSitl(cfg, 4, speedup=20.0) as rig:
        rig.fly()
        truth = wind_ne_m_s(8.0, math.radians(rig.sim.world.air.from_deg))
        d = rig.daemon
    rows = [r for r in d.flight if r["wind_source"] is not None]
    assert len(rows) > 0.9 * len(d.flight)
    assert {r["wind_source"] for r in rows} == {"WIND"}
    got = np.array([r["wind_ne_m_s"] for r in rows])
    assert np.abs(got - truth).max() < 1e-3
    est = np.array([r["wind_estimate_ne_m_s"] for r in d.flight
                    if r["wind_estimate_ne_m_s"] is not None])
    err = np.hypot(*(est - truth).T)
    print(f"\ndaemon's wind triangle against the world's 8 m/s: error median {np.median(err):.3f}"
          f" m/s, max {err.max():.3f} m/s over {len(err)} samples")
    assert len(est) > 0.8 * len(d.flight) and err.max() < 0.3
