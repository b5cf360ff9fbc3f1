"""The planner's p_vis (fixed points) against a Monte Carlo integral of the exact FOV test."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from guidance.models.camera import in_fov
from guidance.planner.cost import pvis_gaussian, pvis_unit_points, visible_reach_m

pytestmark = pytest.mark.unit

TAN_W, TAN_H = 5.0 / 10.6, 3.0 / 10.6
MAX_BANK = math.radians(30.0)
N_MC = 20_000
UNIT_PTS = pvis_unit_points(4, 8)     # as CostModel builds them (pvis_rings=4, per_ring=8)
N_OUTER = 8


@njit(cache=False)
def _mc_fraction(offsets, alt, roll, yaw, tan_w, tan_h):
    hits = 0
    for i in range(offsets.shape[0]):
        if in_fov(offsets[i, 0], offsets[i, 1], alt, roll, 0.0, yaw, tan_w, tan_h):
            hits += 1
    return hits / offsets.shape[0]


def _random_belief(rng):
    """A belief near the (banked) footprint: offset (2,) from the UAV, covariance (2, 2)."""
    alt = float(rng.choice([200.0, 500.0, 1000.0]))
    roll = rng.uniform(-MAX_BANK, MAX_BANK)
    yaw = rng.uniform(-math.pi, math.pi)
    half = math.atan(TAN_W)
    lo, hi = alt * math.tan(-roll - half), alt * math.tan(-roll + half)   # cross-track extent
    cross = 0.5 * (lo + hi) + 0.5 * (hi - lo) * rng.uniform(-1.5, 1.5)
    along = alt * TAN_H / math.cos(roll) * rng.uniform(-1.5, 1.5)
    off = np.array([math.cos(yaw) * along - math.sin(yaw) * cross,
                    math.sin(yaw) * along + math.cos(yaw) * cross])
    eig = 10.0 ** rng.uniform(math.log10(3.0), 4.0, 2)                     # 3 to 1e4 m^2
    a = rng.uniform(0.0, math.pi)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return alt, roll, yaw, off, rot @ np.diag(eig) @ rot.T


def test_pvis_matches_monte_carlo():
    rng = np.random.default_rng(2024)
    diffs, mc = [], []
    for _ in range(250):
        alt, roll, yaw, off, cov = _random_belief(rng)
        un, ue = rng.uniform(-500.0, 500.0, 2)
        reach = visible_reach_m(alt, MAX_BANK, TAN_W, TAN_H)
        p = pvis_gaussian(un + off[0], ue + off[1], cov[0, 0], cov[0, 1], cov[1, 1], un, ue,
                          alt, roll, yaw, TAN_W, TAN_H, UNIT_PTS, N_OUTER, reach)
        samples = rng.multivariate_normal(off, cov, size=N_MC)
        q = _mc_fraction(samples, alt, roll, yaw, TAN_W, TAN_H)
        assert 0.0 <= p <= 1.0
        diffs.append(abs(p - q))
        mc.append(q)
    diffs, mc = np.array(diffs), np.array(mc)
    partial = (mc > 0.02) & (mc < 0.98)
    assert partial.mean() > 0.3                         # the hard cases are well represented
    assert diffs.mean() < 0.02
    assert diffs[partial].mean() < 0.04
    assert diffs.max() < 0.2


def test_pvis_far_and_tight():
    alt = 500.0
    reach = visible_reach_m(alt, MAX_BANK, TAN_W, TAN_H)
    # a tight belief right under the camera: 1
    assert pvis_gaussian(10.0, 10.0, 4.0, 0.0, 4.0, 0.0, 0.0, alt, 0.0, 0.3, TAN_W, TAN_H,
                         UNIT_PTS, N_OUTER, reach) == 1.0
    # far beyond any reach: 0
    assert pvis_gaussian(5000.0, 0.0, 100.0, 0.0, 100.0, 0.0, 0.0, alt, 0.2, 0.0, TAN_W,
                         TAN_H, UNIT_PTS, N_OUTER, reach) == 0.0
    # a tight belief at the nadir at 30 deg bank is out of view (tan 30 > tan 25.25)
    assert pvis_gaussian(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, alt, MAX_BANK, 0.0, TAN_W, TAN_H,
                         UNIT_PTS, N_OUTER, reach) == 0.0


def test_visible_reach_bounds_every_visible_point():
    rng = np.random.default_rng(5)
    for alt in (200.0, 500.0, 1000.0):
        reach = visible_reach_m(alt, MAX_BANK, TAN_W, TAN_H)
        pts = rng.uniform(-2.0 * reach, 2.0 * reach, size=(20_000, 2))
        for roll in (-MAX_BANK, -0.2, 0.0, 0.3, MAX_BANK):
            yaw = rng.uniform(-math.pi, math.pi)
            vis = np.array([in_fov(p[0], p[1], alt, roll, 0.0, yaw, TAN_W, TAN_H) for p in pts])
            assert vis.any()
            assert np.hypot(pts[vis, 0], pts[vis, 1]).max() <= reach
        # and it is tight: at the bank limit a corner of the footprint reaches it
        assert reach > alt * math.tan(math.atan(TAN_W) + MAX_BANK)


def test_unit_points_shape_and_outer_ring_first():
    pts = pvis_unit_points(4, 8)
    assert pts.shape == (32, 2)
    radii = np.hypot(pts[:, 0], pts[:, 1])
    assert np.all(radii[:8] == radii[0]) and np.all(radii[8:] < radii[0])
    np.testing.assert_allclose(pts.mean(axis=0), 0.0, atol=1e-12)


def _fixed_point_fraction(mean_off, cov, alt, roll, yaw):
    """The same fixed points, every one tested: (1/m) sum_j in_fov(mean + L u_j)."""
    l11 = math.sqrt(max(cov[0, 0], 1e-12))
    l21 = cov[0, 1] / l11
    l22 = math.sqrt(max(cov[1, 1] - l21 * l21, 1e-12))
    hits = 0
    for u0, u1 in UNIT_PTS:
        pn = mean_off[0] + l11 * u0
        pe = mean_off[1] + l21 * u0 + l22 * u1
        hits += in_fov(pn, pe, alt, roll, 0.0, yaw, TAN_W, TAN_H)
    return hits / len(UNIT_PTS)


def test_pvis_shortcuts_are_exact():
    """Whatever shortcut pvis_gaussian takes (reach, outer ring, footprint bounds), its value
    is the fraction of its fixed points in view."""
    rng = np.random.default_rng(99)
    n_mid = 0
    for i in range(2000):
        alt, roll, yaw, off, cov = _random_belief(rng)
        if i % 2:
            cov = cov * 10.0 ** rng.uniform(-3.0, 0.0)        # tight clouds too
        reach = visible_reach_m(alt, MAX_BANK, TAN_W, TAN_H)
        p = pvis_gaussian(off[0], off[1], cov[0, 0], cov[0, 1], cov[1, 1], 0.0, 0.0, alt, roll,
                          yaw, TAN_W, TAN_H, UNIT_PTS, N_OUTER, reach)
        assert p == _fixed_point_fraction(off, cov, alt, roll, yaw)
        n_mid += 0.0 < p < 1.0
    assert n_mid > 200
