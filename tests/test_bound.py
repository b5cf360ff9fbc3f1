"""The physical limit of "every target seen in the last 100 s" against a brute force over
frame-time pairs and constructed cases."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from guidance.config import config_from_dict
from guidance.experiment.bound import possible_for, reach_m, window_times

pytestmark = pytest.mark.unit


def _cfg(alt=200.0, n=2):
    return config_from_dict({"scenario": {"altitude_m": alt, "n_targets": n}})


def _brute(cfg, targets):
    """Two targets: any (t_a, t_b) and either order with the straight-line gap closable."""
    r2, v = 2.0 * reach_m(cfg), cfg.uav.max_speed_m_s
    for ta, tb in itertools.product(window_times(cfg), repeat=2):
        if tb < ta:
            continue
        for a, b in ((0, 1), (1, 0)):
            pa = targets[a, :2] + ta * targets[a, 2:]
            pb = targets[b, :2] + tb * targets[b, 2:]
            if np.hypot(*(pa - pb)) - r2 <= v * (tb - ta) + 1e-9:
                return True
    return False


def test_the_window_is_the_frames_of_the_last_100_s():
    t = window_times(_cfg())
    assert t[0] == 300.0 and t[-1] == 398.0 and len(t) == 50


def test_against_brute_force_on_random_pairs():
    cfg = _cfg()
    rng = np.random.default_rng(3)
    results = []
    for _ in range(40):
        pos = rng.uniform(-3000, 3000, (2, 2))
        vel = rng.uniform(-20, 20, (2, 2))
        targets = np.hstack([pos, vel])
        results.append(possible_for(cfg, targets))
        assert results[-1] == _brute(cfg, targets)
    assert any(results) and not all(results)            # both answers were tested


def test_together_is_possible_and_far_apart_racing_away_is_not():
    cfg = _cfg()
    assert possible_for(cfg, np.array([[0.0, 0.0, 10.0, 0.0], [50.0, 0.0, 10.0, 0.0]]))
    # 8 km apart at t = 300 s and 20 m/s apart: 2 R = 610 m, 25 m/s for 100 s is 2.5 km
    apart = np.array([[-2000.0, 0.0, -10.0, 0.0], [0.0, 0.0, 10.0, 0.0]])
    assert not possible_for(cfg, apart)
    assert possible_for(_cfg(alt=3000.0), apart)        # a camera that reaches 4.6 km: yes


def test_one_target_is_always_possible():
    assert possible_for(_cfg(n=1), np.array([[5000.0, 0.0, 10.0, 0.0]]))


# --------------------------------------------------------------------------- the clairvoyant

def _clairvoyant(**over):
    return config_from_dict({"planner": {"kind": "clairvoyant"},
                             "scenario": {"duration_s": 60.0, **over}})


def test_the_daemon_refuses_the_clairvoyant_in_one_line():
    from guidance.config import ConfigError
    from guidance.controller import GuidanceController
    from guidance.cue import Prior

    cfg = _clairvoyant()
    with pytest.raises(ConfigError, match="planner.kind: clairvoyant .* in-process"):
        GuidanceController(cfg, Prior.diffuse(cfg))


@pytest.mark.scenario
def test_the_clairvoyant_plans_on_the_truth_and_learns_only_its_covariance():
    """Its estimates are the truth (error 0); its covariance is the information filter's
    with the detections of the run, so a target seen in every frame ends near R's size."""
    from guidance.mission import run_mission
    from guidance.tracker import Frame
    from guidance.tracker.truth import TruthTracker

    cfg = _clairvoyant(altitude_m=500.0)
    r = run_mission(cfg, 0)
    assert r.error_m_mean == 0.0 and r.all_observed
    truth = {"now": np.array([[100.0, 50.0, 10.0, 0.0]])}
    cov0 = np.diag([100.0, 100.0, 50.0, 50.0])[None]
    tr = TruthTracker(cfg, lambda: truth["now"], cov0, 0.0)
    for i in range(1, 6):                       # the target in view: a detection each frame
        truth["now"] = truth["now"] + np.array([[20.0, 0.0, 0.0, 0.0]])
        z = truth["now"][:, :2] + 3.0               # a detection 4 m off: the mean ignores it
        tr.step(2.0 * i, Frame(2.0 * i, z, np.eye(2)[None] * 25.0, np.zeros((4, 2))))
    np.testing.assert_array_equal(tr.predicted(10.0)[0], truth["now"])
    info = np.linalg.inv(cov0[0])                   # the information filter, by hand
    f = np.eye(4)
    f[0, 2] = f[1, 3] = 2.0
    from guidance.models.kinematics import cv_process_noise
    q = cv_process_noise(2.0, cfg.tracker.accel_noise_var_m2_s4)
    p = cov0[0]
    for _ in range(5):
        p = f @ p @ f.T + q
        info = np.linalg.inv(p)
        info[:2, :2] += np.eye(2) / 25.0
        p = np.linalg.inv(info)
    np.testing.assert_allclose(tr.covs[0], p, rtol=1e-9)
    assert tr.stats.detections_per_track == [5]
