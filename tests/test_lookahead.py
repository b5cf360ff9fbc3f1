"""``mode: lookahead``: robust's cost plus a tail past the horizon flown by the lead-pursuit
law (the cost-to-go of a rollout).

Oracles: the tail's law is the lead-pursuit baseline's own (``guidance.planner.baselines``,
written apart); the tail's cost is re-computed here in plain Python and numpy from the
paper's filter equations (predict, then ``P+ = P- - p_vis K S K'``) along that law's flight;
paper and robust plan as before the tail existed (``planner.tail_*`` change nothing there);
a plan never costs more than the base law alone (the rollout's cost improvement, which
holds because the law is among the seeds).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.config import ConfigError, config_from_dict
from guidance.models.fuel import FuelTable
from guidance.models.kinematics import uav_step
from guidance.models.measurement import measurement_cov
from guidance.planner import Belief, CostModel, NBOPlanner
from guidance.planner import cost as K
from guidance.planner.baselines import LeadPursuitPlanner
from guidance.planner.nbo import _base_law

pytestmark = pytest.mark.unit


def _cfg(mode="lookahead", **planner):
    return config_from_dict({"mode": mode, "scenario": {"altitude_m": 500.0},
                             "planner": planner})


def _belief(target_ne=(300.0, 200.0), target_v=(4.0, -6.0), var=150.0, wind=(0.0, 0.0)):
    means = np.array([[target_ne[0], target_ne[1], target_v[0], target_v[1]]])
    covs = np.diag([var, var, 8.0, 8.0])[None]
    return Belief(np.array([10.0, -20.0, 18.0, 0.3]), means, covs, np.array(wind))


@pytest.mark.parametrize("wind", [(0.0, 0.0), (5.0, -6.0)])
def test_the_tails_law_is_the_lead_pursuit_baselines(wind):
    model = CostModel.from_config(_cfg())
    law = LeadPursuitPlanner(CostModel.from_config(_cfg(step_s=model.tail_step_s)))
    law.wind = wind
    rng = np.random.default_rng(3)
    for _ in range(300):
        n, e = rng.uniform(-800, 800, 2)
        v, hd = rng.uniform(16, 25), rng.uniform(-math.pi, math.pi)
        aim_n, aim_e = rng.uniform(-900, 900, 2) * rng.choice([0.05, 1.0, 3.0])
        dt = model.tail_step_s
        want = law.toward(n, e, v, hd, aim_n, aim_e)
        want = (min(model.max_accel, max(-model.max_accel, want[0])),
                min(model.max_bank, max(-model.max_bank, want[1])))
        got = K.pursuit_control(n, e, v, math.cos(hd), math.sin(hd), aim_n, aim_e, wind[0],
                                wind[1], dt, model.prm)
        assert got == pytest.approx(want, abs=1e-9)


def _tail_cost_python(model, belief, controls):
    """The tail's part of the cost, recomputed: fly the horizon, then the base law, with the
    filter equations in numpy; returns (trace term, power term) as the kernel weighs them."""
    prm, dt, tdt = model.prm, model.step_s, model.tail_step_s
    n, e, v, hd = belief.uav
    wn, we = belief.wind_ne_m_s
    mean = belief.track_means[0]
    p = belief.track_covs[0].copy()
    fuel = FuelTable.paper()

    def predict(p, step, q):
        f = np.eye(4)
        f[0, 2] = f[1, 3] = step
        return f @ p @ f.T + q

    def update(p, t_s, n, e, roll, yaw):
        pos = mean[:2] + t_s * mean[2:]
        pm = predict(p, step, q)
        w = K.pvis_gaussian(pos[0], pos[1], pm[0, 0], pm[0, 1], pm[1, 1], n, e,
                            prm[K.I_ALT], roll, yaw, prm[K.I_TAN_W], prm[K.I_TAN_H],
                            model.unit_pts, model.n_outer, model.reach_m)
        if w == 0.0:
            return pm
        r = np.array(measurement_cov(pos[0] - n, pos[1] - e, prm[K.I_RANGE_FRAC],
                                     prm[K.I_ANGLE_SIG], prm[K.I_REFF_B]))
        rmat = np.array([[r[0], r[1]], [r[1], r[2]]])
        h = np.zeros((2, 4))
        h[0, 0] = h[1, 1] = 1.0
        s = h @ pm @ h.T + rmat
        gain = pm @ h.T @ np.linalg.inv(s)
        return pm - w * gain @ s @ gain.T

    step, q = dt, model.q_mat
    for k, (a, b) in enumerate(controls):
        n, e, v, hd = uav_step(n, e, v, hd, a, b, dt, prm[K.I_MIN_V], prm[K.I_MAX_V], wn, we)
        p = update(p, (k + 1) * dt, n, e, b, hd)
    step, q = tdt, model.q_tail
    traces, power = 0.0, 0.0
    t_end = model.horizon * dt
    for j in range(model.tail_steps):
        ia = min(j + 2, model.tail_steps)
        aim = mean[:2] + (t_end + ia * tdt) * mean[2:]
        a, b = K.pursuit_control(n, e, v, math.cos(hd), math.sin(hd), aim[0], aim[1], wn, we,
                                tdt, prm)
        power += fuel.power_w(v, b)
        n, e, v, hd = uav_step(n, e, v, hd, a, b, tdt, prm[K.I_MIN_V], prm[K.I_MAX_V], wn, we)
        p = update(p, t_end + (j + 1) * tdt, n, e, b, hd)
        traces += np.trace(p)
    return traces * tdt / dt, power * tdt / dt


@pytest.mark.parametrize("wind", [(0.0, 0.0), (6.0, 3.0)])
@pytest.mark.parametrize("target_ne", [(300.0, 200.0), (-900.0, 1400.0)])
def test_the_tails_cost_is_the_filter_along_the_base_law(wind, target_ne):
    """lookahead's cost less robust's is the tail recomputed in Python: the WTP is the
    horizon's in both (the far target is seen at no step of the horizon, so its WTP is on)."""
    la = CostModel.from_config(_cfg(lambda2=7.0))
    rb = CostModel.from_config(_cfg("robust", lambda2=7.0))
    belief = _belief(target_ne, wind=wind)
    rng = np.random.default_rng(5)
    u = rng.uniform(-1, 1, (4, la.horizon, 2)) * [la.max_accel, la.max_bank]
    got = la.problem(belief).cost(u) - rb.problem(belief).cost(u)
    no_wtp = CostModel.from_config(_cfg("robust", lambda2=7.0, wtp_gamma=0.0))
    wtp = rb.problem(belief).cost(u) - no_wtp.problem(belief).cost(u)
    if target_ne[0] < 0:                                 # far: every plan pays a WTP
        assert np.all(wtp > 1e5)
    for c in range(len(u)):
        traces, power = _tail_cost_python(la, belief, u[c])
        assert got[c] == pytest.approx(traces + 7.0 * power / la.horizon, rel=1e-9)
        assert traces > 0.0 and power > 0.0


def test_paper_and_robust_have_no_tail():
    for mode in ("paper", "robust"):
        a = CostModel.from_config(_cfg(mode))
        b = CostModel.from_config(_cfg(mode, tail_steps=3, tail_step_s=9.0))
        assert a.tail_steps == b.tail_steps == 0
        belief = _belief()
        pa, pb = a.problem(belief), b.problem(belief)
        assert pa.nominal_pos.shape[0] == a.horizon + 1
        u = np.random.default_rng(1).uniform(-1, 1, (16, a.horizon, 2)) * [1.0, 0.5]
        assert np.array_equal(pa.cost(u), pb.cost(u))
    la = CostModel.from_config(_cfg(tail_steps=3, tail_step_s=9.0))
    assert (la.tail_steps, la.tail_step_s) == (3, 9.0)
    assert la.problem(_belief()).nominal_pos.shape[0] == la.horizon + 1 + 3


@pytest.mark.parametrize("target", [(150.0, 30.0), (-400.0, 100.0), (50.0, 700.0)])
def test_a_plan_costs_no_more_than_the_base_law_alone(target):
    model = CostModel.from_config(_cfg(lambda2=60.0))
    belief = _belief(target, var=400.0)
    problem = model.problem(belief)
    law = _base_law(problem, model)
    res = NBOPlanner(model).plan(belief)
    assert res.cost <= float(problem.cost(law[None])[0]) * (1 + 1e-12)


def test_the_tails_keys_are_checked():
    for key, bad in (("tail_steps", 0), ("tail_steps", 31), ("tail_step_s", 0.1),
                     ("tail_step_s", 31.0)):
        with pytest.raises(ConfigError, match=f"planner.{key}"):
            _cfg(**{key: bad})
    with pytest.raises(ConfigError, match="mode"):
        config_from_dict({"mode": "clairvoyant"})
    assert _cfg().expects_detection and not _cfg("paper").expects_detection
