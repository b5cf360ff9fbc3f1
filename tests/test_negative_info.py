"""Negative information ("looked and saw nothing") against brute-force Monte Carlo."""

from __future__ import annotations

import numpy as np
import pytest

from guidance.models import footprint_corners_ned_m, points_in_quad
from guidance.tracker import Frame, Tracker
from guidance.tracker.negative_info import condition_on_miss, standard_normal_points

pytestmark = pytest.mark.unit

TAN_W, TAN_H = 5.0 / 10.6, 3.0 / 10.6
N_MC = 400_000
UNIT_PTS = standard_normal_points(256)          # the tracker's default set


def _random_cov(rng, sig):
    a = rng.normal(size=(4, 4))
    c = a @ a.T + 0.5 * np.eye(4)
    d = np.sqrt(np.diag(c))
    return c / np.outer(d, d) * np.outer(sig, sig)


def _mc_posterior(rng, mean, cov, fp, p_detect):
    """Weighted sample moments of the prior times 1 - P_D 1[inside]."""
    x = rng.multivariate_normal(mean, cov, size=N_MC)
    w = 1.0 - p_detect * points_in_quad(np.ascontiguousarray(x[:, :2]), fp)
    p_miss = w.mean()
    w = w / w.sum()
    m = w @ x
    d = x - m
    return m, (w[:, None] * d).T @ d, p_miss


CASES = [  # (alt, roll_deg, yaw, mean, sigma (4,), p_detect)
    (500.0, 0.0, 0.3, [150.0, 200.0, 5.0, -3.0], [100.0, 80.0, 5.0, 4.0], 1.0),
    (500.0, 20.0, 1.3, [-50.0, 60.0, 5.0, -3.0], [120.0, 90.0, 6.0, 3.0], 0.7),
    (200.0, -15.0, -2.0, [30.0, -40.0, 0.0, 0.0], [60.0, 50.0, 4.0, 4.0], 1.0),
    (1000.0, 30.0, 2.5, [-300.0, 350.0, 2.0, 8.0], [250.0, 300.0, 7.0, 7.0], 0.5),
    (200.0, 0.0, 0.0, [0.0, 90.0, 10.0, 0.0], [20.0, 40.0, 3.0, 3.0], 1.0),
    (500.0, -30.0, -0.8, [100.0, -100.0, -5.0, 5.0], [200.0, 150.0, 5.0, 5.0], 0.9),
]


@pytest.mark.parametrize("case", range(len(CASES)))
def test_condition_on_miss_matches_monte_carlo(case):
    alt, roll_deg, yaw, mean, sig, p_detect = CASES[case]
    rng = np.random.default_rng(1000 + case)
    mean, sig = np.array(mean), np.array(sig)
    cov = _random_cov(rng, sig)
    fp = footprint_corners_ned_m(0.0, 0.0, alt, np.radians(roll_deg), yaw, TAN_W, TAN_H)
    got_m, got_c, got_pm = condition_on_miss(mean, cov, UNIT_PTS, fp, p_detect)
    want_m, want_c, want_pm = _mc_posterior(rng, mean, cov, fp, p_detect)
    # the case is informative: the look moved the track by a fair fraction of sigma
    assert 0.05 < want_pm < 0.99
    assert np.max(np.abs(want_m - mean) / sig) > 0.05
    # mean within a few percent of the prior's sigma
    np.testing.assert_array_less(np.abs(got_m - want_m) / sig, 0.04)
    # covariance within ~10%, relative to the posterior's own scales
    s = np.sqrt(np.diag(want_c))
    np.testing.assert_array_less(np.abs(got_c - want_c) / np.outer(s, s), 0.10)
    assert got_pm == pytest.approx(want_pm, abs=0.03)
    np.testing.assert_array_equal(got_c, got_c.T)
    assert np.all(np.linalg.eigvalsh(got_c) > 0)


def _far_prior():
    mean = np.array([5000.0, 5000.0, 3.0, 1.0])
    cov = np.array([[400.0, 50.0, 10.0, 0.0],
                    [50.0, 100.0, 0.0, 5.0],
                    [10.0, 0.0, 50.0, 0.0],
                    [0.0, 5.0, 0.0, 50.0]])
    fp = footprint_corners_ned_m(0.0, 0.0, 500.0, 0.0, 0.0, TAN_W, TAN_H)
    return mean, cov, fp


def test_prior_outside_footprint_is_certain_miss():
    mean, cov, fp = _far_prior()
    m, c, p_miss = condition_on_miss(mean, cov, UNIT_PTS, fp, 1.0)
    assert p_miss == 1.0
    # approximately unchanged (the quadrature's own error, well under 1% of sigma)
    np.testing.assert_allclose(m, mean, atol=0.01 * np.sqrt(np.diag(cov)).min())


@pytest.mark.parametrize("p_detect", [1.0, 0.6])
def test_prior_outside_footprint_unchanged(p_detect):
    mean, cov, fp = _far_prior()
    m, c, p_miss = condition_on_miss(mean, cov, UNIT_PTS, fp, p_detect)
    assert p_miss == 1.0
    np.testing.assert_allclose(m, mean, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(c, cov, rtol=1e-9, atol=1e-9)


def test_robust_far_out_of_view_track_matches_prediction(make_cfg):
    mean, cov, fp = _far_prior()
    trackers = {mode: Tracker(make_cfg(mode=mode), mean[None], cov[None], 0.0)
                for mode in ("paper", "robust")}
    for k in range(1, 101):
        for tr in trackers.values():
            assert tr.step(2.0 * k, Frame(2.0 * k, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
    paper, robust = trackers["paper"], trackers["robust"]
    np.testing.assert_allclose(robust.means, paper.means, rtol=0, atol=1.0)
    np.testing.assert_allclose(robust.covs, paper.covs, rtol=0.01,
                               atol=0.01 * np.abs(paper.covs).max())


def test_prior_fully_in_view_with_pd_one_is_surprise():
    fp = footprint_corners_ned_m(0.0, 0.0, 500.0, 0.0, 0.0, TAN_W, TAN_H)
    mean = np.array([0.0, 0.0, 1.0, 1.0])
    cov = np.diag([25.0, 25.0, 4.0, 4.0])
    m, c, p_miss = condition_on_miss(mean, cov, UNIT_PTS, fp, 1.0)
    assert p_miss == 0.0
    np.testing.assert_array_equal(m, mean)
    np.testing.assert_array_equal(c, cov)
    # with P_D < 1 the miss is possible and tells nothing about where in view it is
    m2, c2, p_miss2 = condition_on_miss(mean, cov, UNIT_PTS, fp, 0.8)
    assert p_miss2 == pytest.approx(0.2)


@pytest.mark.parametrize("p_detect", [1.0, 0.7])
def test_robust_tracker_empty_frame_moves_track_out_of_footprint(make_cfg, p_detect):
    fp = footprint_corners_ned_m(0.0, 0.0, 500.0, 0.0, 0.0, TAN_W, TAN_H)
    # footprint: |north| <= 141.5, |east| <= 235.8; the track sits inside, 36 m from the
    # east edge, spread mostly east-west
    mean = np.array([[0.0, 200.0, 0.0, 0.0]])
    cov = np.diag([40.0 ** 2, 120.0 ** 2, 0.5, 0.5])[None]
    assert points_in_quad(mean[:, :2].copy(), fp)[0]
    cfg = make_cfg(mode="robust", camera={"p_detect": p_detect})
    tr = Tracker(cfg, mean, cov, 0.0)
    assert tr.step(2.0, Frame(2.0, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
    if p_detect == 1.0:
        assert not points_in_quad(tr.means[:, :2].copy(), fp)[0]
        assert tr.means[0, 1] > 235.8
    else:
        assert tr.means[0, 1] > 200.0 + 30.0            # pushed out towards the edge
    assert np.trace(tr.covs[0][:2, :2]) < np.trace(cov[0][:2, :2])
    # the paper-mode tracker does not move it at all
    tp = Tracker(make_cfg(mode="paper", camera={"p_detect": p_detect}), mean, cov, 0.0)
    assert tp.step(2.0, Frame(2.0, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
    np.testing.assert_allclose(tp.means[0, :2], [0.0, 200.0])
