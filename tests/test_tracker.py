"""Oracle tests of the Kalman update and the tracker's frame handling."""

from __future__ import annotations

import numpy as np
import pytest
from filterpy.common import Q_discrete_white_noise
from filterpy.kalman import KalmanFilter

from guidance.models import footprint_corners_ned_m, measurement_cov
from guidance.tracker import Frame, Tracker, kalman

pytestmark = pytest.mark.unit

H = np.hstack([np.eye(2), np.zeros((2, 2))])
ALT = 500.0
TAN_W, TAN_H = 5.0 / 10.6, 3.0 / 10.6


def _random_spd(rng, n, scale):
    a = rng.normal(size=(n, n))
    return scale * (a @ a.T / n + 0.2 * np.eye(n))


def _f(dt):
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    return f


def _r(d):
    r_nn, r_ne, r_ee = measurement_cov(d[0], d[1], 0.10, 0.01, 10.0)
    return np.array([[r_nn, r_ne], [r_ne, r_ee]])


def _footprint(un=0.0, ue=0.0, roll=0.0, yaw=0.0):
    return footprint_corners_ned_m(un, ue, ALT, roll, yaw, TAN_W, TAN_H)


# --------------------------------------------------------------------------- Kalman update

def test_update_is_information_form():
    rng = np.random.default_rng(21)
    for _ in range(100):
        p = _random_spd(rng, 4, rng.uniform(1, 1e4))
        x = rng.normal(0, 100, 4)
        r = _random_spd(rng, 2, rng.uniform(0.1, 1e3))
        z = rng.normal(0, 100, 2)
        x_post, p_post, y, s = kalman.update(x, p, z, r)
        p_inv, r_inv = np.linalg.inv(p), np.linalg.inv(r)
        p_want = np.linalg.inv(p_inv + H.T @ r_inv @ H)       # P+ = (P^-1 + H'R^-1H)^-1
        x_want = p_want @ (p_inv @ x + H.T @ r_inv @ z)       # x+ = P+(P^-1 x + H'R^-1 z)
        np.testing.assert_allclose(p_post, p_want, rtol=1e-7, atol=1e-9 * np.abs(p).max())
        np.testing.assert_allclose(x_post, x_want, rtol=1e-7, atol=1e-7 * (1 + np.abs(x).max()))
        np.testing.assert_allclose(y, z - x[:2], rtol=1e-12)
        np.testing.assert_allclose(s, p[:2, :2] + r, rtol=1e-12)
        np.testing.assert_array_equal(p_post, p_post.T)


def test_predict_update_match_filterpy():
    rng = np.random.default_rng(22)
    for _ in range(50):
        dt = float(rng.uniform(0.2, 3.0))
        var = float(rng.uniform(0.01, 1.0))
        p = _random_spd(rng, 4, rng.uniform(1, 1e3))
        x = rng.normal(0, 50, 4)
        r = _random_spd(rng, 2, rng.uniform(0.1, 1e2))
        z = rng.normal(0, 50, 2)
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = x.reshape(4, 1).copy()
        kf.P = p.copy()
        kf.F = _f(dt)
        kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=var, block_size=2, order_by_dim=False)
        kf.H = H.copy()
        kf.R = r.copy()
        kf.predict()
        xm, pm = kalman.predict(x, p, dt, var)
        np.testing.assert_allclose(xm, kf.x.ravel(), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(pm, kf.P, rtol=1e-12, atol=1e-12)
        kf.update(z.reshape(2, 1))
        xp, pp, _, s = kalman.update(xm, pm, z, r)
        np.testing.assert_allclose(xp, kf.x.ravel(), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(pp, kf.P, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(s, kf.S, rtol=1e-12)


def test_gaussian_likelihood_and_mahalanobis():
    from scipy.stats import multivariate_normal

    rng = np.random.default_rng(23)
    for _ in range(20):
        s = _random_spd(rng, 2, rng.uniform(1, 100))
        y = rng.normal(0, 5, 2)
        assert kalman.gaussian_likelihood(y, s) == pytest.approx(
            multivariate_normal(np.zeros(2), s).pdf(y), rel=1e-10)
        assert kalman.mahalanobis2(y, s) == pytest.approx(y @ np.linalg.inv(s) @ y, rel=1e-10)


# ------------------------------------------------------------------------------ Tracker

MEAN0 = np.array([[10.0, -20.0, 3.0, 1.0], [900.0, 900.0, -2.0, 0.0]])
COV0 = np.repeat(np.diag([100.0, 100.0, 50.0, 50.0])[None], 2, axis=0)


def _tracker(make_cfg, mode="paper", means=MEAN0, covs=COV0, t0=0.0):
    return Tracker(make_cfg(mode=mode), means, covs, t0)


def _frame(t, pos, covs, fp=None):
    pos = np.asarray(pos, dtype=float).reshape(-1, 2)
    covs = np.asarray(covs, dtype=float).reshape(-1, 2, 2)
    return Frame(t, pos, covs, _footprint() if fp is None else fp)


def _snapshot(tr):
    return tr.means.copy(), tr.covs.copy(), tr.t_s


def _assert_unchanged(tr, snap):
    means, covs, t_s = snap
    np.testing.assert_array_equal(tr.means, means)
    np.testing.assert_array_equal(tr.covs, covs)
    assert tr.t_s == t_s


GOOD_R = np.array([[4.0, 0.5], [0.5, 2.0]])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("where", ["position", "covariance"])
def test_non_finite_detection_rejected(make_cfg, bad, where):
    for mode in ("paper", "robust"):
        tr = _tracker(make_cfg, mode)
        assert tr.step(2.0, _frame(2.0, [[0.0, 0.0]], [GOOD_R]))   # a good frame first
        snap = _snapshot(tr)
        pos = np.array([[10.0, 5.0], [30.0, -40.0]])
        covs = np.array([GOOD_R, GOOD_R])
        if where == "position":
            pos[1, 0] = bad
        else:
            covs[0, 1, 1] = bad
        assert tr.step(4.0, _frame(4.0, pos, covs)) is False
        assert tr.stats.rejected_frames == 1
        assert tr.stats.rejected_detections == 2
        assert tr.stats.frames == 1
        _assert_unchanged(tr, snap)


def test_non_finite_footprint_rejected(make_cfg):
    tr = _tracker(make_cfg)
    snap = _snapshot(tr)
    fp = _footprint()
    fp[2, 1] = np.nan
    assert tr.step(2.0, _frame(2.0, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp)) is False
    assert tr.stats.rejected_frames == 1
    _assert_unchanged(tr, snap)


@pytest.mark.parametrize("bad_r", [
    [[1.0, 2.0], [2.0, 1.0]],        # indefinite
    [[-1.0, 0.0], [0.0, -1.0]],      # negative definite
    [[0.0, 0.0], [0.0, 0.0]],        # singular
    [[4.0, 1.0], [0.0, 4.0]],        # not symmetric
])
def test_non_pd_detection_covariance_rejected(make_cfg, bad_r):
    for mode in ("paper", "robust"):
        tr = _tracker(make_cfg, mode)
        snap = _snapshot(tr)
        frame = _frame(2.0, [[0.0, 0.0], [5.0, 5.0], [9.0, 9.0]], [GOOD_R, bad_r, GOOD_R])
        assert tr.step(2.0, frame) is False
        assert tr.stats.rejected_frames == 1
        assert tr.stats.rejected_detections == 3
        _assert_unchanged(tr, snap)


def test_time_backwards_rejected_state_unchanged(make_cfg):
    tr = _tracker(make_cfg)
    assert tr.step(10.0)
    snap = _snapshot(tr)
    assert tr.step(8.0) is False
    assert tr.step(9.0, _frame(9.0, [[0.0, 0.0]], [GOOD_R])) is False
    assert tr.stats.rejected_frames == 2
    _assert_unchanged(tr, snap)
    # a frame whose time differs from the step time is rejected too
    assert tr.step(12.0, _frame(11.0, [[0.0, 0.0]], [GOOD_R])) is False
    assert tr.stats.rejected_frames == 3
    _assert_unchanged(tr, snap)
    # and the tracker still works afterwards
    assert tr.step(12.0, _frame(12.0, np.zeros((0, 2)), np.zeros((0, 2, 2))))
    assert tr.t_s == 12.0


def test_time_backwards_counts_rejected_detections(make_cfg):
    tr = _tracker(make_cfg)
    assert tr.step(10.0)
    assert tr.step(9.0, _frame(9.0, [[0.0, 0.0], [1.0, 1.0]], [GOOD_R, GOOD_R])) is False
    assert tr.stats.rejected_frames == 1
    assert tr.stats.rejected_detections == 2


def test_non_finite_time_rejected(make_cfg):
    tr = _tracker(make_cfg)
    snap = _snapshot(tr)
    assert tr.step(float("nan")) is False
    assert tr.step(float("inf")) is False
    _assert_unchanged(tr, snap)
    assert tr.stats.rejected_frames == 2


@pytest.mark.parametrize("uav_ne", [(0.0, 0.0), (3000.0, -3000.0)])
def test_empty_frame_paper_mode_is_prediction(make_cfg, uav_ne):
    """Paper mode: information only from detections, whether the track is in view or not."""
    tr = _tracker(make_cfg, "paper")
    fp = _footprint(*uav_ne)
    dt = 2.0
    f = _f(dt)
    q = Q_discrete_white_noise(dim=2, dt=dt, var=0.1, block_size=2, order_by_dim=False)
    want_m = MEAN0 @ f.T
    want_c = np.array([f @ c @ f.T + q for c in COV0])
    assert tr.step(dt, _frame(dt, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp))
    np.testing.assert_allclose(tr.means, want_m, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(tr.covs, want_c, rtol=1e-12, atol=1e-12)
    assert tr.stats.frames == 1 and tr.stats.rejected_frames == 0


def test_predicted_does_not_change_state(make_cfg):
    tr = _tracker(make_cfg)
    snap = _snapshot(tr)
    m, c = tr.predicted(6.0)
    _assert_unchanged(tr, snap)
    np.testing.assert_allclose(m, MEAN0 @ _f(6.0).T)
    assert c.shape == (2, 4, 4)


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_single_detection_single_track_is_kalman(make_cfg, mode):
    """JPDA with one track fully in view, one detection, no clutter, P_D = 1: plain KF."""
    mean0 = np.array([[40.0, -25.0, 4.0, -3.0]])
    cov0 = np.diag([100.0, 100.0, 50.0, 50.0])[None]
    tr = Tracker(make_cfg(mode=mode), mean0, cov0, 0.0)
    dt = 2.0
    uav = np.array([30.0, -20.0])
    z = np.array([52.0, -35.0])
    r = _r(z - uav)
    frame = Frame(dt, z[None], r[None], _footprint(*uav))
    assert tr.step(dt, frame)

    kf = KalmanFilter(dim_x=4, dim_z=2)
    kf.x = mean0[0].reshape(4, 1).copy()
    kf.P = cov0[0].copy()
    kf.F = _f(dt)
    kf.Q = Q_discrete_white_noise(dim=2, dt=dt, var=0.1, block_size=2, order_by_dim=False)
    kf.H = H.copy()
    kf.R = r
    kf.predict()
    kf.update(z.reshape(2, 1))
    np.testing.assert_allclose(tr.means[0], kf.x.ravel(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tr.covs[0], kf.P, rtol=1e-9, atol=1e-9)
    assert tr.stats.detections_per_track == [1]
    # the update did something: the trace dropped below the prediction's
    assert np.trace(tr.covs[0]) < np.trace(_f(dt) @ cov0[0] @ _f(dt).T) - 100.0


def test_detection_of_one_track_leaves_far_track_predicted(make_cfg):
    """Two tracks, one detection next to the first: the second (out of view) is only
    predicted, the first gets the Kalman update."""
    tr = _tracker(make_cfg, "paper")
    dt = 2.0
    pred_m = MEAN0 @ _f(dt).T
    z = pred_m[0, :2] + np.array([-3.0, 4.0])
    r = _r(z)
    assert tr.step(dt, _frame(dt, z[None], r[None]))
    xm, pm = kalman.predict(MEAN0[0], COV0[0], dt, 0.1)
    xp, pp, _, _ = kalman.update(xm, pm, z, r)
    np.testing.assert_allclose(tr.means[0], xp, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tr.covs[0], pp, rtol=1e-9, atol=1e-9)
    xm1, pm1 = kalman.predict(MEAN0[1], COV0[1], dt, 0.1)
    np.testing.assert_allclose(tr.means[1], xm1, rtol=1e-12)
    np.testing.assert_allclose(tr.covs[1], pm1, rtol=1e-12)


# --------------------------------------------------------------------------- lost-track restart

def _astray(make_cfg, mode, **cfg):
    """Two tracks, the first walked 400 m off its target; one detection of that target near
    the UAV (outside the first track's gate) and one of the second target in its gate."""
    means = np.array([[400.0, 0.0, 30.0, 0.0], [20.0, 30.0, 0.0, 0.0]])
    covs = np.repeat(np.diag([400.0, 400.0, 20.0, 20.0])[None], 2, axis=0)
    tr = Tracker(make_cfg(mode=mode, **cfg), means, covs, 0.0)
    dt = 2.0
    z = np.array([[-30.0, -40.0], [21.0, 31.0]])
    r = np.array([_r(d) for d in z])
    return tr, _frame(dt, z, r), means, covs, z, r


@pytest.mark.parametrize("mode", ["paper", "robust"])
def test_ungated_detection_restarts_the_lost_track_in_robust_mode_only(make_cfg, mode):
    tr, frame, means, covs, z, r = _astray(make_cfg, mode)
    assert tr.step(2.0, frame)
    assert tr.stats.ungated_detections == 1
    # the second track takes its own detection in both modes: a Kalman update
    xm, pm = kalman.predict(means[1], covs[1], 2.0, 0.1)
    xp, pp, _, _ = kalman.update(xm, pm, z[1], r[1])
    np.testing.assert_allclose(tr.means[1], xp, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(tr.covs[1], pp, rtol=1e-9, atol=1e-9)
    if mode == "robust":        # restarted at the detection: P = diag(R, 50 I), velocity 0
        assert tr.stats.restarts == 1 and tr.stats.detections_per_track == [1, 1]
        np.testing.assert_array_equal(tr.means[0], [z[0, 0], z[0, 1], 0.0, 0.0])
        want = np.zeros((4, 4))
        want[:2, :2] = r[0]
        want[2, 2] = want[3, 3] = 50.0
        np.testing.assert_array_equal(tr.covs[0], want)
    else:                       # the paper's tracker drops it: the track is only predicted
        assert tr.stats.restarts == 0 and tr.stats.detections_per_track == [0, 1]
        xm0, _ = kalman.predict(means[0], covs[0], 2.0, 0.1)
        np.testing.assert_allclose(tr.means[0], xm0, rtol=1e-12)


def test_with_clutter_an_ungated_detection_is_clutter(make_cfg):
    tr, frame, means, _, _, _ = _astray(make_cfg, "robust", camera={"clutter_per_frame": 0.5})
    assert tr.step(2.0, frame)
    assert tr.stats.restarts == 0 and tr.stats.ungated_detections == 1
    assert np.hypot(*(tr.means[0, :2] - frame.positions_ne_m[0])) > 300.0
