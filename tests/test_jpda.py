"""JPDA association weights against brute-force enumeration of the joint events."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from guidance.tracker.jpda import association_weights

pytestmark = pytest.mark.unit


def brute_force_beta(lik, gated, pd, clutter_density):
    """Enumerate every injective partial assignment detection -> track (or clutter)."""
    n_t, n_d = lik.shape
    beta = np.zeros((n_t, n_d + 1))
    total = 0.0
    for assign in itertools.product(range(-1, n_t), repeat=n_d):
        tracks = [t for t in assign if t >= 0]
        if len(tracks) != len(set(tracks)):
            continue                                     # a track takes at most one detection
        if any(t >= 0 and not gated[t, j] for j, t in enumerate(assign)):
            continue                                     # only inside the gates
        w = 1.0
        for j, t in enumerate(assign):
            if t >= 0:
                w *= pd[t] * lik[t, j] / clutter_density
        for t in range(n_t):
            if t not in tracks:
                w *= 1.0 - pd[t]
        total += w
        for j, t in enumerate(assign):
            if t >= 0:
                beta[t, j] += w
        for t in range(n_t):
            if t not in tracks:
                beta[t, n_d] += w
    return beta / total


def _instance(rng, n_t, n_d):
    lik = rng.lognormal(mean=-6.0, sigma=2.0, size=(n_t, n_d))
    gated = rng.random((n_t, n_d)) < 0.7
    pd = rng.uniform(0.05, 0.99, n_t)
    density = float(10.0 ** rng.uniform(-7, -2))
    return lik, gated, pd, density


@pytest.mark.parametrize("n_t", [1, 2, 3])
@pytest.mark.parametrize("n_d", [0, 1, 2, 3, 4])
def test_matches_brute_force(n_t, n_d):
    rng = np.random.default_rng(100 * n_t + n_d)
    for _ in range(25):
        lik, gated, pd, density = _instance(rng, n_t, n_d)
        got = association_weights(lik, gated, pd, density)
        want = brute_force_beta(lik, gated, pd, density)
        assert got.shape == (n_t, n_d + 1)
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(got.sum(axis=1), 1.0, rtol=1e-12)
        # ungated pairs get nothing
        assert np.all(got[:, :n_d][~gated] == 0.0)
        # a detection's total over tracks is a probability too
        assert np.all(got[:, :n_d].sum(axis=0) <= 1.0 + 1e-12)


def test_all_gated_dense_instance():
    """Every pair gated and comparable likelihoods: many competing events."""
    rng = np.random.default_rng(7)
    for _ in range(20):
        lik = rng.uniform(1e-4, 1e-3, size=(3, 4))
        gated = np.ones((3, 4), dtype=bool)
        pd = rng.uniform(0.5, 0.95, 3)
        got = association_weights(lik, gated, pd, 1e-4)
        want = brute_force_beta(lik, gated, pd, 1e-4)
        np.testing.assert_allclose(got, want, rtol=1e-9)
        assert np.all(got > 0.0)


@pytest.mark.parametrize("n_t", [1, 2, 3])
def test_zero_detections_all_miss(n_t):
    rng = np.random.default_rng(n_t)
    for pd in (rng.uniform(0.01, 0.99, n_t), np.full(n_t, 1.0 - 1e-9), np.full(n_t, 1e-3)):
        beta = association_weights(np.zeros((n_t, 0)), np.zeros((n_t, 0), dtype=bool), pd,
                                   1e-12)
        assert beta.shape == (n_t, 1)
        np.testing.assert_array_equal(beta, np.ones((n_t, 1)))


def test_ungated_detections_are_clutter():
    rng = np.random.default_rng(3)
    lik = rng.uniform(0.1, 1.0, size=(2, 3))
    gated = np.zeros((2, 3), dtype=bool)
    beta = association_weights(lik, gated, np.array([0.6, 0.9]), 1e-6)
    np.testing.assert_allclose(beta[:, :3], 0.0)
    np.testing.assert_allclose(beta[:, 3], 1.0)


def test_single_pair_closed_form():
    # one track, one detection: beta_1 = r / (r + 1 - pd), r = pd lik / lambda
    pd, lik, lam = 0.8, 2e-4, 1e-5
    r = pd * lik / lam
    beta = association_weights(np.array([[lik]]), np.array([[True]]), np.array([pd]), lam)
    np.testing.assert_allclose(beta, [[r / (r + 1 - pd), (1 - pd) / (r + 1 - pd)]], rtol=1e-12)
