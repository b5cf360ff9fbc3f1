"""The ring (a velocity-unknown track as a mixture over its heading) against its oracles:
the prior's moments in closed form, a brute-force particle posterior of the scenario's own
target model (known speed, uniform heading), and the planner's cost of a track split into
identical rows."""

from __future__ import annotations

import numpy as np
import pytest

from guidance.config import ConfigError, config_from_dict
from guidance.models import footprint_corners_ned_m, points_in_quad
from guidance.planner import Belief, CostModel
from guidance.planner.problem import ring_spread
from guidance.tracker import Frame, Tracker
from guidance.tracker.ring import fold_ring, mixture_moments, ring_prior

pytestmark = pytest.mark.unit

COV0 = np.diag([100.0, 100.0, 50.0, 50.0])          # SPEC: the cue's covariance
MEAN0 = np.zeros(4)                                 # velocity unknown: 0
TAN_W, TAN_H = 5.0 / 10.6, 3.0 / 10.6


def _cfg(mode="lookahead", k=8, **over):
    return config_from_dict({"mode": mode, "tracker": {"ring_components": k}, **over})


@pytest.mark.parametrize("k", [3, 8, 16])
@pytest.mark.parametrize("vel_cov", [[[50.0, 0.0], [0.0, 50.0]], [[30.0, 12.0], [12.0, 80.0]]])
def test_the_ring_has_the_prior_s_moments(k, vel_cov):
    cov = COV0.copy()
    cov[2:, 2:] = vel_cov
    mean = np.array([10.0, -20.0, 1.0, 2.0])
    ring = ring_prior(mean, cov, k)
    m, c = ring.moments()
    np.testing.assert_allclose(m, mean, atol=1e-9)
    np.testing.assert_allclose(c, cov, atol=1e-9)
    assert ring.weights.sum() == pytest.approx(1.0)
    # the components' velocities on one ellipse: same whitened radius, k headings
    white = np.linalg.solve(np.linalg.cholesky(cov[2:, 2:]), (ring.means[:, 2:] - mean[2:]).T)
    radius = np.hypot(*white)
    np.testing.assert_allclose(radius, radius[0])
    assert len(np.unique(np.round(np.arctan2(white[1], white[0]), 9))) == k


def test_no_ring_for_a_correlated_prior_or_too_few_components():
    cov = COV0.copy()
    cov[0, 2] = cov[2, 0] = 20.0
    assert ring_prior(MEAN0, cov, 8) is None
    assert ring_prior(MEAN0, COV0, 2) is None


def test_ring_components_is_lookahead_s_only_and_refuses_one_or_two():
    assert Tracker(_cfg("robust"), MEAN0[None], COV0[None], 0.0).rings == [None]
    assert Tracker(_cfg("lookahead", 0), MEAN0[None], COV0[None], 0.0).rings == [None]
    assert len(Tracker(_cfg(), MEAN0[None], COV0[None], 0.0).rings[0].weights) == 8
    for bad in (1, 2, -1, 65):
        with pytest.raises(ConfigError, match="tracker.ring_components"):
            _cfg(k=bad)


# --------------------------------------------------------------------------- particle oracle

def _particles(rng, n, t_s, speed=10.0, accel_var=0.1):
    """The scenario's target model: position N(0, 100 I), speed 10 m/s, heading uniform, then
    t_s of constant velocity with the tracker's white-noise acceleration."""
    th = rng.uniform(0.0, 2.0 * np.pi, n)
    p0 = rng.normal(0.0, 10.0, (n, 2))
    v = speed * np.column_stack([np.cos(th), np.sin(th)])
    # integrated white-noise acceleration over t: position var q t^3 / 3 per axis
    noise = rng.normal(0.0, np.sqrt(accel_var * t_s ** 3 / 3.0), (n, 2))
    return p0 + v * t_s + noise


def _log_density(pts, weights, means, covs):
    """log of sum_k w_k N(pts; m_k, C_k), position marginals."""
    out = np.zeros(len(pts))
    for w, m, c in zip(weights, means, covs, strict=True):
        d = pts - m[:2]
        ci = np.linalg.inv(c[:2, :2])
        q = np.einsum("na,ab,nb->n", d, ci, d)
        out += w * np.exp(-0.5 * q) / (2 * np.pi * np.sqrt(np.linalg.det(c[:2, :2])))
    return np.log(np.maximum(out, 1e-300))


def _posterior_fit(tracker, pts, wts):
    """Mean log density of the weighted true-posterior particles under the tracker's belief:
    the ring's mixture where it has one, else its Gaussian (higher is better)."""
    ring = tracker.rings[0]
    if ring is None:
        ll = _log_density(pts, [1.0], tracker.means[:1], tracker.covs[:1])
    else:
        ll = _log_density(pts, ring.weights, ring.means, ring.covs)
    return float(wts @ ll)


def test_after_a_miss_the_ring_holds_the_true_posterior_where_one_gaussian_cannot():
    """20 s after the cue, a look at one side of the ring saw nothing. The true posterior
    (particles of the scenario's model, weighted by the miss) is a ring with a gap. Against
    it the ring's mixture scores 0.5 nat a particle or more above the one Gaussian (0.7 at
    the time of writing), and its mean is less than half as far from the truth's (17 m
    against 46 m)."""
    rng = np.random.default_rng(5)
    t = 20.0
    fp = footprint_corners_ned_m(170.0, 0.0, 500.0, 0.0, 0.0, TAN_W, TAN_H)  # 283 x 472 m
    pts = _particles(rng, 200_000, t)
    w = 1.0 - points_in_quad(np.ascontiguousarray(pts), fp)
    w = w / w.sum()
    true_mean = w @ pts
    fits, off = {}, {}
    for k in (0, 8):
        tr = Tracker(_cfg(k=k), MEAN0[None], COV0[None], 0.0)
        tr.step(t, Frame(t, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
        fits[k] = _posterior_fit(tr, pts, w)
        off[k] = float(np.hypot(*(tr.means[0, :2] - true_mean)))
    assert tr.rings[0] is not None and tr.rings[0].weights.sum() == pytest.approx(1.0)
    assert fits[8] > fits[0] + 0.5, fits
    assert off[8] < 0.5 * off[0], off


def test_detections_of_a_moving_target_collapse_the_ring_to_its_heading():
    """A target at 10 m/s heading 135 deg, seen every 2 s: the ring gives way to one
    Gaussian within five frames, whose velocity is the target's within 2 m/s."""
    cfg = _cfg()
    tr = Tracker(cfg, MEAN0[None], COV0[None], 0.0)
    v = 10.0 * np.array([np.cos(np.radians(135)), np.sin(np.radians(135))])
    collapsed_at = None
    for i in range(1, 9):
        t = 2.0 * i
        z = v * t
        fp = footprint_corners_ned_m(z[0], z[1], 200.0, 0.0, 0.0, TAN_W, TAN_H)
        tr.step(t, Frame(t, z[None], np.eye(2)[None] * 9.0, fp))
        if tr.rings[0] is None and collapsed_at is None:
            collapsed_at = i
    assert collapsed_at is not None and collapsed_at <= 5
    assert np.hypot(*(tr.means[0, 2:] - v)) < 2.0


def test_mixture_moments_closed_form():
    w = np.array([0.25, 0.75])
    means = np.array([[0.0, 0.0, 1.0, 0.0], [4.0, 0.0, -1.0, 0.0]])
    covs = np.array([np.eye(4), 2.0 * np.eye(4)])
    m, c = mixture_moments(w, means, covs)
    np.testing.assert_allclose(m, [3.0, 0.0, -0.5, 0.0])
    # var_x = sum w (P + d^2) = 0.25 (1 + 9) + 0.75 (2 + 1) = 4.75; cov(x, vx) from the means
    assert c[0, 0] == pytest.approx(4.75) and c[2, 2] == pytest.approx(0.25 * 1 + 0.75 * 2 + 0.75)
    assert c[0, 2] == pytest.approx(0.25 * (-3) * 1.5 + 0.75 * 1 * (-0.5))


# --------------------------------------------------------------------------- planner rows

def _model(mode="lookahead", lambda2=400.0, alt=200.0):
    cfg = config_from_dict({"mode": mode, "scenario": {"altitude_m": alt},
                            "planner": {"lambda2": lambda2}})
    return CostModel.from_config(cfg)


@pytest.mark.parametrize("mode", ["paper", "robust", "lookahead"])
def test_a_track_split_into_identical_rows_costs_what_the_track_does(mode):
    """Rows of one owner that are the same Gaussian have no spread; their weighted traces
    and their WTP are the single track's, for any plan."""
    rng = np.random.default_rng(1)
    model = _model(mode)
    uav = np.array([0.0, 0.0, 20.0, 0.3])
    means = np.array([[300.0, 150.0, 4.0, -3.0], [-200.0, 400.0, 0.0, 5.0]])
    covs = np.array([np.diag([400.0, 300.0, 20.0, 20.0]), np.diag([900.0, 900.0, 40.0, 40.0])])
    one = model.problem(Belief(uav, means, covs))
    k = 4
    rows = Belief(uav, np.concatenate([means[:1], np.repeat(means[1:], k, axis=0)]),
                  np.concatenate([covs[:1], np.repeat(covs[1:], k, axis=0)]),
                  track_weights=np.concatenate([[1.0], np.full(k, 1.0 / k)]),
                  track_owner=np.array([0] + [1] * k))
    split = model.problem(rows)
    assert np.all(split.spread == 0.0)
    u = rng.uniform(-1, 1, (64, model.horizon, 2)) * np.array([model.max_accel, model.max_bank])
    np.testing.assert_allclose(split.cost(u), one.cost(u), rtol=1e-12)


def test_ring_spread_closed_form():
    nominal = np.array([[[0.0, 0.0], [2.0, 0.0], [10.0, 10.0]]])       # one step, 3 rows
    vel = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    s = ring_spread(nominal, vel, np.array([0.5, 0.5, 1.0]), np.array([0, 0, 1]))
    # rows 0, 1: positions 1 m either side of their mean, velocities 1 m/s: 1 + 1 = 2
    np.testing.assert_allclose(s, [[2.0, 2.0, 0.0]])


def test_looking_where_a_ring_component_is_counts_its_spread_as_found():
    """Two candidate plans that differ only in where they look: the one whose footprint
    holds a heavy component pays less spread than one that sees none, and a component's
    weight scales what finding it is worth."""
    model = _model("robust", lambda2=0.0, alt=500.0)
    uav = np.array([0.0, 0.0, 20.0, 0.0])
    base = np.array([[200.0, 0.0, 0.0, 0.0], [-200.0, 0.0, 0.0, 0.0]])
    covs = np.repeat(np.diag([400.0, 400.0, 1.0, 1.0])[None], 2, axis=0)
    straight = np.zeros((1, model.horizon, 2))          # flies north, over row 0

    def cost(weights):
        b = Belief(uav, base, covs, track_weights=np.array(weights), track_owner=[0, 0])
        return model.problem(b).cost(straight)[0]

    heavy_ahead, light_ahead = cost([0.9, 0.1]), cost([0.1, 0.9])
    assert heavy_ahead < light_ahead


def test_a_component_almost_wholly_in_view_that_saw_nothing_stays_positive_definite():
    """Negative information leaves a component that was nearly all in view with the few
    quadrature points outside, whose spread can be of rank one (a run at 200 m found it:
    a singular matrix). The folded ring's covariances are positive definite."""
    ring = ring_prior(MEAN0, COV0, 4)
    u = np.array([1.0, 0.5, 0.2, 0.1])
    rank_one = 400.0 * np.outer(u, u)
    miss = [(ring.means[k], rank_one if k == 0 else ring.covs[k]) for k in range(4)]
    det = [[] for _ in range(4)]
    out = fold_ring(ring, miss, det, np.array([0.99, 0.0, 0.0, 0.0]), np.zeros((4, 0)),
                    np.array([1.0]), 1.0)
    assert np.all(np.linalg.eigvalsh(out.covs) > 0.0)
    out.collapsed()                                     # Mahalanobis distances: no error
