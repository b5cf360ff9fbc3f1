"""The planner's nominal belief (equation 3) and cost (equation 6) rebuilt step by step."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.models import FuelTable, cv_process_noise, cv_transition, in_fov, measurement_cov
from guidance.models.kinematics import GRAVITY_M_S2
from guidance.planner.cost import pvis_gaussian
from guidance.planner.problem import Belief, CostModel

pytestmark = pytest.mark.unit

H_POS = np.hstack([np.eye(2), np.zeros((2, 2))])
TAN_W, TAN_H = 5.0 / 10.6, 3.0 / 10.6


def _euler(uav0, controls, dt, vmin, vmax):
    """The paper's explicit Euler, written out again (old values on the right)."""
    n, e, v, h = uav0
    out = [(n, e, v, h)]
    for a, b in controls:
        n, e, h, v = (n + v * dt * math.cos(h), e + v * dt * math.sin(h),
                      h + GRAVITY_M_S2 * dt * math.tan(b) / v, min(max(v + a * dt, vmin), vmax))
        out.append((n, e, v, h))
    return np.array(out)


def _dist_to_rect(p_uav, centre, heading, half_along, half_cross):
    """Distance from a point to the heading-oriented rectangle around ``centre``."""
    u = np.array([math.cos(heading), math.sin(heading)])        # along the heading
    w = np.array([-math.sin(heading), math.cos(heading)])       # to the right
    d = p_uav - centre
    local = np.array([d @ u, d @ w])
    nearest = np.clip(local, [-half_along, -half_cross], [half_along, half_cross])
    return float(np.linalg.norm(local - nearest))


def reference_rollout(cfg, belief, controls, robust, model=None, frames=1):
    """(cost, trajectory, traces, info) of equation 6 with a zero-noise Kalman filter."""
    alt = cfg.scenario.altitude_m
    dt = cfg.planner.step_s
    h = cfg.planner.horizon_steps
    f = cv_transition(dt)
    q = cv_process_noise(dt, 0.1)
    traj = _euler(belief.uav, controls, dt, cfg.uav.min_speed_m_s, cfg.uav.max_speed_m_s)
    n_t = len(belief.track_means)
    traces = np.zeros((h, n_t))
    seen = np.zeros(n_t, dtype=bool)
    pvis_seen = []
    p_final = []
    for t in range(n_t):
        xi = belief.track_means[t].copy()
        p = belief.track_covs[t].copy()
        for k in range(h):
            xi = f @ xi                                          # nominal mean, no noise
            pm = f @ p @ f.T + q                                 # P- = F P F' + Q
            un, ue, _, hd = traj[k + 1]
            bank = controls[k, 1]
            d = xi[:2] - (un, ue)
            vis = in_fov(d[0], d[1], alt, bank, 0.0, hd, TAN_W, TAN_H)
            seen[t] |= vis
            r_nn, r_ne, r_ee = measurement_cov(d[0], d[1], 0.10, 0.01, 10.0)
            r = np.array([[r_nn, r_ne], [r_ne, r_ee]]) / frames
            if robust:
                w = pvis_gaussian(xi[0], xi[1], pm[0, 0], pm[0, 1], pm[1, 1], un, ue, alt, bank,
                                  hd, TAN_W, TAN_H, model.unit_pts, model.n_outer, model.reach_m)
                pvis_seen.append(w)
                s = H_POS @ pm @ H_POS.T + r                      # S = H P- H' + R
                k_gain = pm @ H_POS.T @ np.linalg.inv(s)          # K = P- H' S^-1
                p = pm - w * k_gain @ s @ k_gain.T                # P+ = P- - p_vis K S K'
            elif vis:
                # equation 3, information form: P+ = [P-^-1 + H' R^-1 H]^-1
                p = np.linalg.inv(np.linalg.inv(pm) + H_POS.T @ np.linalg.inv(r) @ H_POS)
            else:
                p = pm
            traces[k, t] = np.trace(p)
        p_final.append((xi, p))
    fuel = FuelTable.paper()
    b = np.mean([fuel.power_w(traj[k, 2], abs(controls[k, 1])) for k in range(h)])
    wtp, dist = 0.0, 0.0
    unseen = [t for t in range(n_t) if not seen[t]]
    if unseen:
        qi = max(unseen, key=lambda t: traces[-1, t])
        dist = _dist_to_rect(traj[-1, :2], p_final[qi][0][:2], traj[-1, 3], alt * TAN_H,
                             alt * TAN_W)
        wtp = cfg.planner.wtp_gamma * dist * traces[-1, qi]
    lam1, lam2 = cfg.planner.lambda1, cfg.planner.lambda2
    cost = lam1 * traces.sum() + lam2 * b + wtp
    info = {"seen": seen, "wtp": wtp, "dist": dist, "b": b, "pvis": pvis_seen}
    return cost, traj, traces, info


def _random_case(rng, n_targets=2, alt=500.0):
    heading = rng.uniform(-math.pi, math.pi)
    uav = np.array([rng.uniform(-100, 100), rng.uniform(-100, 100), rng.uniform(16, 25),
                    heading])
    means, covs = [], []
    for t in range(n_targets):
        if t == 0:      # near the UAV's path: in view at some steps, not at others
            rng_ahead = rng.uniform(0.0, 250.0 + alt)
            off = rng.uniform(-150.0 - alt, 150.0 + alt)
            pos = uav[:2] + rng_ahead * np.array([math.cos(heading), math.sin(heading)]) \
                + off * np.array([-math.sin(heading), math.cos(heading)])
        else:           # far away: never in view, carries the WTP
            ang = rng.uniform(-math.pi, math.pi)
            pos = uav[:2] + rng.uniform(800.0, 2500.0) * np.array([math.cos(ang), math.sin(ang)])
        vel_ang = rng.uniform(-math.pi, math.pi)
        vel = 10.0 * np.array([math.cos(vel_ang), math.sin(vel_ang)])
        means.append(np.concatenate([pos, vel]))
        a = rng.normal(size=(4, 4))
        c = a @ a.T / 4.0 + 0.2 * np.eye(4)
        sig = np.array([rng.uniform(5, 100), rng.uniform(5, 100), rng.uniform(1, 8),
                        rng.uniform(1, 8)])
        d = np.sqrt(np.diag(c))
        covs.append(c / np.outer(d, d) * np.outer(sig, sig))
    controls = np.column_stack([rng.uniform(-2.0, 2.0, 6),
                                rng.uniform(-math.radians(30), math.radians(30), 6)])
    # some sequences hold the bank at the limit, some fly wings level
    if rng.random() < 0.25:
        controls[:, 1] = rng.choice([-1.0, 0.0, 1.0]) * math.radians(30)
    return Belief(uav, np.array(means), np.array(covs)), controls


CONFIGS = [(200.0, 1.0, 0.0), (500.0, 1.0, 5.0), (1000.0, 1.0, 20.0), (500.0, 2.0, 1.0)]


def _term_models(make_cfg, mode, alt):
    """Models that isolate one term each: (trace sum, B, WTP)."""
    weights = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 250.0)]
    return [CostModel.from_config(make_cfg(
        mode=mode, scenario={"altitude_m": alt},
        planner={"lambda1": l1, "lambda2": l2, "wtp_gamma": g})) for l1, l2, g in weights]


@pytest.mark.parametrize("alt,lam1,lam2", CONFIGS)
def test_paper_mode_nominal_and_cost(make_cfg, alt, lam1, lam2):
    cfg = make_cfg(mode="paper", scenario={"altitude_m": alt},
                   planner={"lambda1": lam1, "lambda2": lam2})
    model = CostModel.from_config(cfg)
    terms = _term_models(make_cfg, "paper", alt)
    rng = np.random.default_rng(int(alt + 10 * lam2))
    n_vis = n_hidden = n_wtp = n_no_wtp = 0
    for _ in range(40):
        belief, controls = _random_case(rng, n_targets=int(rng.integers(1, 3)), alt=alt)
        problem = model.problem(belief)
        cost, traj, traces = problem.rollout(controls)
        want_cost, want_traj, want_traces, info = reference_rollout(cfg, belief, controls,
                                                                    robust=False)
        np.testing.assert_allclose(traj, want_traj, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(traces, want_traces, rtol=1e-9)
        assert cost == pytest.approx(want_cost, rel=1e-9)
        assert problem.cost(controls[None])[0] == pytest.approx(cost, rel=1e-12)
        # term by term
        j_trace, j_fuel, j_wtp = (m.problem(belief).rollout(controls)[0] for m in terms)
        assert j_trace == pytest.approx(want_traces.sum(), rel=1e-9)
        assert j_fuel == pytest.approx(info["b"], rel=1e-12)
        assert j_wtp == pytest.approx(info["wtp"], rel=1e-9, abs=1e-9)
        n_wtp += info["wtp"] > 0
        n_no_wtp += info["wtp"] == 0
        n_vis += int(info["seen"][0])
        n_hidden += int(not info["seen"][0])
    # the cases exercised every branch
    assert n_vis > 3 and n_hidden > 3
    assert n_wtp > 3 and n_no_wtp > 3


def test_paper_mode_visible_step_is_information_update(make_cfg):
    """A target under the camera at every step: every step is a full update, no WTP."""
    cfg = make_cfg(mode="paper", scenario={"altitude_m": 500.0})
    model = CostModel.from_config(cfg)
    uav = np.array([0.0, 0.0, 20.0, 0.0])
    cov = np.diag([100.0, 100.0, 50.0, 50.0])
    belief = Belief(uav, np.array([[0.0, 0.0, 20.0, 0.0]]), cov[None])   # flies with the UAV
    controls = np.zeros((6, 2))
    cost, _, traces = model.problem(belief).rollout(controls)
    want_cost, _, want_traces, info = reference_rollout(cfg, belief, controls, robust=False)
    assert info["seen"].all() and info["wtp"] == 0.0
    np.testing.assert_allclose(traces, want_traces, rtol=1e-9)
    assert cost == pytest.approx(want_cost, rel=1e-9)
    assert cost == pytest.approx(traces.sum(), rel=1e-12)          # lambda 1:0, no WTP
    # the same target far away: pure prediction, the trace grows step by step
    far = Belief(uav, np.array([[5000.0, 0.0, 0.0, 0.0]]), cov[None])
    cost_far, traj_far, traces_far = model.problem(far).rollout(controls)
    f, q = cv_transition(2.0), cv_process_noise(2.0, 0.1)
    p = cov.copy()
    for k in range(6):
        p = f @ p @ f.T + q
        assert traces_far[k, 0] == pytest.approx(np.trace(p), rel=1e-12)
    d = _dist_to_rect(traj_far[-1, :2], np.array([5000.0, 0.0]), 0.0, 500 * TAN_H, 500 * TAN_W)
    assert cost_far == pytest.approx(traces_far.sum() + 250.0 * d * traces_far[-1, 0], rel=1e-9)


def test_frames_per_step_divides_r(make_cfg):
    cfg = make_cfg(mode="paper", scenario={"altitude_m": 500.0})
    model = CostModel.from_config(cfg, frames_per_step=2)
    rng = np.random.default_rng(77)
    for _ in range(10):
        belief, controls = _random_case(rng, 1)
        _, _, traces = model.problem(belief).rollout(controls)
        _, _, want, _ = reference_rollout(cfg, belief, controls, robust=False, frames=2)
        np.testing.assert_allclose(traces, want, rtol=1e-9)


@pytest.mark.parametrize("alt,lam1,lam2", CONFIGS)
def test_robust_mode_pvis_weighted_update(make_cfg, alt, lam1, lam2):
    cfg = make_cfg(mode="robust", scenario={"altitude_m": alt},
                   planner={"lambda1": lam1, "lambda2": lam2})
    model = CostModel.from_config(cfg)
    rng = np.random.default_rng(1000 + int(alt + 10 * lam2))
    pvis = []
    for _ in range(40):
        belief, controls = _random_case(rng, n_targets=int(rng.integers(1, 3)), alt=alt)
        cost, traj, traces = model.problem(belief).rollout(controls)
        want_cost, want_traj, want_traces, info = reference_rollout(cfg, belief, controls,
                                                                    robust=True, model=model)
        np.testing.assert_allclose(traj, want_traj, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(traces, want_traces, rtol=1e-9)
        assert cost == pytest.approx(want_cost, rel=1e-9)
        pvis.extend(info["pvis"])
    pvis = np.array(pvis)
    assert np.any(pvis == 0.0) and np.any(pvis > 0.4)
    assert np.sum((pvis > 0.0) & (pvis < 1.0)) > 5              # partial looks exercised


def test_robust_and_paper_differ_only_by_pvis(make_cfg):
    """Same belief and controls: with the target tight and centred, p_vis = 1 and the two
    modes agree; with the target on the footprint's edge they differ."""
    uav = np.array([0.0, 0.0, 20.0, 0.0])
    controls = np.zeros((6, 2))
    models = {m: CostModel.from_config(make_cfg(mode=m)) for m in ("paper", "robust")}
    tight = Belief(uav, np.array([[0.0, 0.0, 20.0, 0.0]]), np.diag([4.0, 4.0, 0.1, 0.1])[None])
    tp = models["paper"].problem(tight).rollout(controls)[2]
    tr = models["robust"].problem(tight).rollout(controls)[2]
    np.testing.assert_allclose(tp, tr, rtol=1e-12)
    edge = Belief(uav, np.array([[0.0, 500 * TAN_W - 1.0, 20.0, 0.0]]),
                  np.diag([400.0, 400.0, 1.0, 1.0])[None])
    ep = models["paper"].problem(edge).rollout(controls)[2]
    er = models["robust"].problem(edge).rollout(controls)[2]
    assert np.all(er > ep)             # p_vis about 1/2 < 1: less information than "seen"
