"""Oracle tests of the shared models: Table I, the camera, the measurement noise, kinematics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise

from guidance.models import (
    CameraGeometry,
    FuelTable,
    cv_process_noise,
    cv_transition,
    energy_wh,
    footprint_corners_ned_m,
    in_fov,
    measurement_cov,
    points_in_quad,
    uav_step,
)
from guidance.models.kinematics import GRAVITY_M_S2

pytestmark = pytest.mark.unit

TABLE = {  # paper, Table I: speed -> (wings level W, 30 deg bank W)
    14.0: (95.0, 110.0),
    20.0: (105.0, 120.0),
    25.0: (112.0, 135.0),
    30.0: (119.0, 145.0),
    35.0: (130.0, 160.0),
}
BANK30 = math.radians(30.0)


# --------------------------------------------------------------------------- fuel (Table I)

@pytest.mark.parametrize("speed", sorted(TABLE))
def test_table_points_exact(speed):
    fuel = FuelTable.paper()
    level, banked = TABLE[speed]
    assert fuel.power_w(speed, 0.0) == level
    assert fuel.power_w(speed, BANK30) == banked
    assert fuel.power_w(speed, -BANK30) == banked


@pytest.mark.parametrize("lo,hi", [(14.0, 20.0), (20.0, 25.0), (25.0, 30.0), (30.0, 35.0)])
def test_linear_in_speed_midpoints(lo, hi):
    fuel = FuelTable.paper()
    mid = 0.5 * (lo + hi)
    for col, bank in ((0, 0.0), (1, BANK30)):
        want = 0.5 * (TABLE[lo][col] + TABLE[hi][col])
        assert fuel.power_w(mid, bank) == pytest.approx(want, rel=1e-12)
    # and at a quarter of the way: linear, not just symmetric
    q = lo + 0.25 * (hi - lo)
    want = 0.75 * TABLE[lo][0] + 0.25 * TABLE[hi][0]
    assert fuel.power_w(q, 0.0) == pytest.approx(want, rel=1e-12)


@pytest.mark.parametrize("speed", [14.0, 17.0, 20.0, 22.5, 25.0, 27.5, 30.0, 32.5, 35.0])
def test_linear_in_bank(speed):
    fuel = FuelTable.paper()
    p0, p30 = fuel.power_w(speed, 0.0), fuel.power_w(speed, BANK30)
    for frac in (0.25, 0.5, 0.75):
        bank = frac * BANK30
        want = p0 + frac * (p30 - p0)
        assert fuel.power_w(speed, bank) == pytest.approx(want, rel=1e-12)
        assert fuel.power_w(speed, -bank) == pytest.approx(want, rel=1e-12)


def test_bilinear_midpoint_value():
    fuel = FuelTable.paper()
    # (17 m/s, 15 deg): level 100, banked 115, halfway 107.5
    assert fuel.power_w(17.0, math.radians(15.0)) == pytest.approx(107.5, rel=1e-12)
    assert fuel.power_w(22.5, math.radians(-15.0)) == pytest.approx(0.5 * (108.5 + 127.5))


def test_bank_sign_symmetry_random():
    fuel = FuelTable.paper()
    rng = np.random.default_rng(1)
    for v, b in zip(rng.uniform(14, 35, 50), rng.uniform(0, BANK30, 50), strict=True):
        assert fuel.power_w(v, b) == fuel.power_w(v, -b)


def test_energy_400s_wings_level_14():
    fuel = FuelTable.paper()
    e = energy_wh(np.full(400, fuel.power_w(14.0, 0.0)), 1.0)
    assert e == pytest.approx(10.5556, abs=1e-4)
    assert round(e, 2) == 10.56
    # same with the planner step of 2 s
    assert energy_wh(np.full(200, fuel.power_w(14.0, 0.0)), 2.0) == pytest.approx(e, rel=1e-12)


def test_energy_floor_16():
    fuel = FuelTable.paper()
    p = fuel.power_w(16.0, 0.0)
    assert p == pytest.approx(98.3333, abs=1e-4)
    assert round(p, 2) == 98.33
    e = energy_wh(np.full(400, p), 1.0)
    assert round(e, 2) == 10.93
    # it is the floor over the flight envelope (16..25 m/s, |bank| <= 30 deg)
    vv, bb = np.meshgrid(np.linspace(16, 25, 37), np.linspace(-BANK30, BANK30, 25))
    powers = [fuel.power_w(v, b) for v, b in zip(vv.ravel(), bb.ravel(), strict=True)]
    assert min(powers) == pytest.approx(p, rel=1e-12)


# --------------------------------------------------------------------------------- camera

def test_fov_angles(geo):
    assert geo.fov_w_deg == pytest.approx(50.5, abs=0.05)
    assert geo.fov_h_deg == pytest.approx(31.6, abs=0.05)
    assert geo.tan_half_w == pytest.approx(5.0 / 10.6)
    assert geo.tan_half_h == pytest.approx(3.0 / 10.6)
    other = CameraGeometry.from_sensor(3.0, 5.0, 5.3)      # swapped: width and height swap
    assert other.fov_w_deg == pytest.approx(geo.fov_h_deg)


def _rect_visible(dn, de, z, yaw, tan_w, tan_h):
    """The paper's wings-level footprint rectangle, in the heading frame."""
    along = math.cos(yaw) * dn + math.sin(yaw) * de
    cross = -math.sin(yaw) * dn + math.cos(yaw) * de
    return abs(along) <= z * tan_h and abs(cross) <= z * tan_w, along, cross


@pytest.mark.parametrize("alt", [200.0, 500.0, 1000.0])
def test_in_fov_wings_level_is_paper_rectangle(geo, alt):
    rng = np.random.default_rng(int(alt))
    n = 4000
    span = 2.0 * alt * geo.tan_half_w
    pts = rng.uniform(-span, span, size=(n, 2))
    yaws = rng.uniform(-math.pi, math.pi, n)
    n_in = 0
    for (dn, de), yaw in zip(pts, yaws, strict=True):
        want, along, cross = _rect_visible(dn, de, alt, yaw, geo.tan_half_w, geo.tan_half_h)
        # stay clear of the boundary by a hair so rounding cannot decide
        if (abs(abs(along) - alt * geo.tan_half_h) < 1e-6
                or abs(abs(cross) - alt * geo.tan_half_w) < 1e-6):
            continue
        got = in_fov(dn, de, alt, 0.0, 0.0, yaw, geo.tan_half_w, geo.tan_half_h)
        assert got == want, (dn, de, yaw)
        n_in += want
    assert 0.1 * n < n_in < 0.5 * n      # both outcomes well exercised


def test_in_fov_needs_point_below(geo):
    # a point at the camera's height or above is never in view
    assert not in_fov(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h)
    assert not in_fov(0.0, 0.0, -100.0, 0.0, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h)
    assert in_fov(0.0, 0.0, 100.0, 0.0, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h)


@pytest.mark.parametrize("bank_deg", [-30.0, -20.0, -10.0, 5.0, 15.0, 25.0, 30.0])
def test_banked_cross_track_interval(geo, bank_deg):
    """At along = 0 a point is in view iff its angle from the vertical, measured to the
    right, lies within the half-FOV of the boresight, which a right-wing-down bank swings to
    the left: |atan(cross / z) + bank| <= FOV_w / 2."""
    alt = 500.0
    bank = math.radians(bank_deg)
    half = math.atan(geo.tan_half_w)
    n_in = 0
    for yaw in (0.0, 1.0, -2.5):
        for cross in np.linspace(-1500.0, 1500.0, 601):
            ang = math.atan(cross / alt) + bank
            if abs(abs(ang) - half) < 1e-7:
                continue
            want = abs(ang) <= half
            dn, de = -math.sin(yaw) * cross, math.cos(yaw) * cross
            got = in_fov(dn, de, alt, bank, 0.0, yaw, geo.tan_half_w, geo.tan_half_h)
            assert got == want, (yaw, cross)
            n_in += want
    assert n_in > 0


def _cross_centroid(geo, bank, alt=500.0):
    cross = np.linspace(-3 * alt, 3 * alt, 3001)
    vis = [in_fov(0.0, c, alt, bank, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h) for c in cross]
    return float(np.mean(cross[np.array(vis)]))


def test_positive_bank_shifts_footprint_left(geo):
    # heading north, east is to the right: right wing down moves the footprint west (left)
    assert abs(_cross_centroid(geo, 0.0)) < 1.0
    assert _cross_centroid(geo, math.radians(20.0)) < -100.0
    assert _cross_centroid(geo, math.radians(-20.0)) > 100.0
    # mirror symmetry: bank -> -bank mirrors the footprint across the track
    rng = np.random.default_rng(7)
    for _ in range(500):
        dn, de = rng.uniform(-800, 800, 2)
        b = rng.uniform(-BANK30, BANK30)
        assert (in_fov(dn, de, 500.0, b, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h)
                == in_fov(dn, -de, 500.0, -b, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h))


@pytest.mark.parametrize("alt", [200.0, 500.0, 1000.0])
def test_nadir_out_of_view_at_30_in_view_at_20(geo, alt):
    tw, th = geo.tan_half_w, geo.tan_half_h
    for yaw in (0.0, 0.7, -2.0):
        for sgn in (1.0, -1.0):
            assert not in_fov(0.0, 0.0, alt, sgn * math.radians(30.0), 0.0, yaw, tw, th)
            assert in_fov(0.0, 0.0, alt, sgn * math.radians(20.0), 0.0, yaw, tw, th)


def _body(d, roll, yaw):
    """NED -> body with an independently written 3-2-1 rotation (pitch 0)."""
    cy, sy, cr, sr = math.cos(yaw), math.sin(yaw), math.cos(roll), math.sin(roll)
    rz = np.array([[cy, sy, 0.0], [-sy, cy, 0.0], [0.0, 0.0, 1.0]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, sr], [0.0, -sr, cr]])
    return rx @ rz @ np.asarray(d, dtype=float)


def _random_pose(rng, span_m: float) -> tuple[float, float, float, float, float]:
    """A camera pose drawn in the order the tests always drew it: height, roll within 45 deg,
    yaw, and the UAV's north / east within +-span_m."""
    alt = float(rng.choice([200.0, 500.0, 1000.0]))
    roll = rng.uniform(-math.radians(45), math.radians(45))
    yaw = rng.uniform(-math.pi, math.pi)
    un, ue = rng.uniform(-span_m, span_m, 2)
    return alt, roll, yaw, float(un), float(ue)


def test_footprint_corners_on_boundary(geo):
    rng = np.random.default_rng(11)
    tw, th = geo.tan_half_w, geo.tan_half_h
    for _ in range(200):
        alt, roll, yaw, un, ue = _random_pose(rng, 1000.0)
        corners = footprint_corners_ned_m(un, ue, alt, roll, yaw, tw, th)
        centroid = corners.mean(axis=0)
        for c in corners:
            b = _body([c[0] - un, c[1] - ue, alt], roll, yaw)
            assert b[2] > 0
            assert abs(b[0]) / b[2] == pytest.approx(th, rel=1e-9)
            assert abs(b[1]) / b[2] == pytest.approx(tw, rel=1e-9)
            out = c + 1e-6 * (c - centroid)
            inn = c - 1e-6 * (c - centroid)
            assert in_fov(inn[0] - un, inn[1] - ue, alt, roll, 0.0, yaw, tw, th)
            assert not in_fov(out[0] - un, out[1] - ue, alt, roll, 0.0, yaw, tw, th)


def test_footprint_wings_level_is_rectangle(geo):
    alt = 500.0
    c = footprint_corners_ned_m(0.0, 0.0, alt, 0.0, 0.0, geo.tan_half_w, geo.tan_half_h)
    a, w = alt * geo.tan_half_h, alt * geo.tan_half_w
    # front-right, front-left, back-left, back-right (heading north, east right)
    np.testing.assert_allclose(c, [[a, w], [a, -w], [-a, -w], [-a, w]], atol=1e-9)


def test_points_in_quad_agrees_with_in_fov(geo):
    rng = np.random.default_rng(12)
    tw, th = geo.tan_half_w, geo.tan_half_h
    total_in = 0
    for _ in range(60):
        alt, roll, yaw, un, ue = _random_pose(rng, 500.0)
        corners = footprint_corners_ned_m(un, ue, alt, roll, yaw, tw, th)
        lo, hi = corners.min(axis=0), corners.max(axis=0)
        pad = 0.2 * (hi - lo)
        pts = rng.uniform(lo - pad, hi + pad, size=(400, 2))
        inside = points_in_quad(pts, corners)
        ref = np.array([in_fov(p[0] - un, p[1] - ue, alt, roll, 0.0, yaw, tw, th)
                        for p in pts])
        np.testing.assert_array_equal(inside, ref)
        # reversed winding gives the same answer
        np.testing.assert_array_equal(points_in_quad(pts, corners[::-1].copy()), ref)
        total_in += int(ref.sum())
    assert 0.2 * 60 * 400 < total_in < 0.9 * 60 * 400


# ----------------------------------------------------------------------- measurement noise

def test_measurement_cov_eigen():
    rng = np.random.default_rng(3)
    for _ in range(300):
        d = rng.uniform(-2000, 2000, 2)
        r_nn, r_ne, r_ee = measurement_cov(d[0], d[1], 0.10, 0.01, 10.0)
        cov = np.array([[r_nn, r_ne], [r_ne, r_ee]])
        r_eff = math.sqrt(d @ d + 100.0)
        vals, vecs = np.linalg.eigh(cov)
        np.testing.assert_allclose(vals, [(0.01 * r_eff) ** 2, (0.1 * r_eff) ** 2], rtol=1e-9)
        along = d / np.linalg.norm(d)
        assert abs(vecs[:, 1] @ along) == pytest.approx(1.0, abs=1e-9)   # range axis = bearing
        # and the closed form M diag M'
        a = math.atan2(d[1], d[0])
        m = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        want = m @ np.diag([(0.1 * r_eff) ** 2, (0.01 * r_eff) ** 2]) @ m.T
        np.testing.assert_allclose(cov, want, rtol=1e-9, atol=1e-9 * want.max())


def test_measurement_cov_at_zero_range():
    r_nn, r_ne, r_ee = measurement_cov(0.0, 0.0, 0.10, 0.01, 10.0)
    cov = np.array([[r_nn, r_ne], [r_ne, r_ee]])
    assert np.all(np.isfinite(cov))
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(cov)), [0.1 ** 2, 1.0 ** 2],
                               rtol=1e-12)


# ------------------------------------------------------------------------------ kinematics

def test_uav_step_closed_form():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n, e = rng.uniform(-1e3, 1e3, 2)
        v = rng.uniform(16, 25)
        h = rng.uniform(-math.pi, math.pi)
        a = rng.uniform(-2, 2)
        b = rng.uniform(-BANK30, BANK30)
        dt = rng.choice([0.1, 1.0, 2.0])
        got = uav_step(n, e, v, h, a, b, dt, 16.0, 25.0)
        want = (n + v * dt * math.cos(h), e + v * dt * math.sin(h),
                min(max(v + a * dt, 16.0), 25.0), h + GRAVITY_M_S2 * dt * math.tan(b) / v)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-9)


def test_uav_step_old_values_on_the_right():
    # speed changes 20 -> 24 but position and turn rate use the old 20 m/s and old heading
    n, e, v, h = uav_step(0.0, 0.0, 20.0, 0.0, 2.0, BANK30, 2.0, 16.0, 25.0)
    assert (n, e) == pytest.approx((40.0, 0.0))
    assert v == pytest.approx(24.0)
    assert h == pytest.approx(GRAVITY_M_S2 * 2.0 * math.tan(BANK30) / 20.0)
    assert h > 0          # positive bank turns right (clockwise from north)


def test_uav_step_speed_clipping():
    assert uav_step(0.0, 0.0, 17.0, 0.0, -2.0, 0.0, 2.0, 16.0, 25.0)[2] == 16.0
    assert uav_step(0.0, 0.0, 24.0, 0.0, 2.0, 0.0, 2.0, 16.0, 25.0)[2] == 25.0
    assert uav_step(0.0, 0.0, 20.0, 0.0, 1.5, 0.0, 2.0, 16.0, 25.0)[2] == pytest.approx(23.0)
    # the position step uses the old speed even when the new one is clipped
    assert uav_step(0.0, 0.0, 24.0, 0.0, 2.0, 0.0, 2.0, 16.0, 25.0)[0] == pytest.approx(48.0)


@pytest.mark.parametrize("dt,var", [(0.7, 0.1), (2.0, 0.1), (1.3, 0.37)])
def test_cv_process_noise_is_filterpy(dt, var):
    want = Q_discrete_white_noise(dim=2, dt=dt, var=var, block_size=2, order_by_dim=False)
    np.testing.assert_allclose(cv_process_noise(dt, var), want, rtol=1e-12, atol=0)


def test_cv_transition():
    f = cv_transition(1.5)
    x = np.array([1.0, 2.0, 3.0, -4.0])
    np.testing.assert_allclose(f @ x, [1.0 + 4.5, 2.0 - 6.0, 3.0, -4.0])
