"""The NBO planner on cases whose best plan is known, and against brute-force enumeration."""

import itertools
import math

import numpy as np
import pytest

from guidance.config import config_from_dict
from guidance.models.fuel import FuelTable
from guidance.planner import Belief, CostModel, NBOPlanner, SLSQPPlanner

pytestmark = pytest.mark.unit


def _cfg(**planner):
    return config_from_dict({"mode": "robust", "scenario": {"altitude_m": 500.0},
                             "planner": planner})


def _belief(target_ne, target_v=(0.0, 0.0), heading=0.0, speed=20.0, var=100.0):
    means = np.array([[target_ne[0], target_ne[1], target_v[0], target_v[1]]])
    covs = np.diag([var, var, 10.0, 10.0])[None]
    return Belief(np.array([0.0, 0.0, speed, heading]), means, covs)


def _brute_force(model, belief):
    """Best cost over bank in {-1, 0, 1} per step x constant accel in {-1, 0, 1}."""
    problem = model.problem(belief)
    banks = np.array(list(itertools.product((-1.0, 0.0, 1.0), repeat=model.horizon)))
    seqs = []
    for a in (-1.0, 0.0, 1.0):
        seqs.append(np.stack([np.full_like(banks, a), banks], axis=-1))
    u = np.concatenate(seqs) * [model.max_accel, model.max_bank]
    return float(problem.cost(u).min())


def test_fuel_only_plan_is_the_closed_form():
    # lambda1 = 0, gamma = 0: only B counts; best is wings level, slowing at the limit
    model = CostModel.from_config(_cfg(lambda1=0.0, lambda2=1.0, wtp_gamma=0.0))
    res = NBOPlanner(model).plan(_belief((100.0, 0.0)))
    fuel = FuelTable.paper()
    speeds = [20.0, 16.0, 16.0, 16.0, 16.0, 16.0]          # 20 - 2 * 2 s = 16, then floor
    best = np.mean([fuel.power_w(v, 0.0) for v in speeds])
    assert res.cost == pytest.approx(best, rel=1e-9)
    assert np.allclose(res.controls[:5, 1], 0.0, atol=1e-9)
    assert res.controls[0, 0] == pytest.approx(-model.max_accel)


@pytest.mark.parametrize("mode", ["paper", "robust"])
@pytest.mark.parametrize("target", [(150.0, 30.0), (-400.0, 100.0), (50.0, 600.0),
                                    (900.0, -900.0)])
def test_never_worse_than_a_brute_force_lattice(mode, target):
    cfg = config_from_dict({"mode": mode, "scenario": {"altitude_m": 200.0}})
    model = CostModel.from_config(cfg)
    belief = _belief(target, target_v=(-5.0, 8.0), heading=0.4, var=400.0)
    res = NBOPlanner(model).plan(belief)
    assert res.cost <= _brute_force(model, belief) * (1 + 1e-9)


def test_target_out_of_view_to_the_right_turns_right():
    model = CostModel.from_config(_cfg())
    belief = _belief((0.0, 800.0))                            # east of a north-bound UAV
    res = NBOPlanner(model).plan(belief)
    assert res.controls[0, 1] > math.radians(10.0)
    # the plan closes the distance to the target, and no lattice plan does better
    d6 = math.hypot(res.trajectory[-1, 0], res.trajectory[-1, 1] - 800.0)
    assert d6 < 800.0 - 50.0
    assert res.cost <= _brute_force(model, belief) * (1 + 1e-9)


def test_target_behind_turns_around():
    model = CostModel.from_config(_cfg())
    res = NBOPlanner(model).plan(_belief((-900.0, 0.0)))     # straight behind
    assert abs(res.controls[0, 1]) > math.radians(20.0)
    heading_end = res.trajectory[-1, 3]
    assert math.cos(heading_end) < 0.5                         # no longer flying away


def test_target_dead_ahead_is_kept_in_view():
    cfg = _cfg()
    model = CostModel.from_config(cfg)
    belief = _belief((120.0, 0.0), target_v=(10.0, 0.0))
    res = NBOPlanner(model).plan(belief)
    # every nominal step updates the track (trace stays far below the unobserved growth)
    prior = np.trace(belief.track_covs[0])
    assert np.all(res.traces[:, 0] < prior)
    assert res.cost <= _brute_force(model, belief) * (1 + 1e-9)


def test_plan_is_deterministic_and_inside_the_bounds():
    model = CostModel.from_config(_cfg(lambda2=5.0))
    belief = _belief((300.0, -200.0), target_v=(3.0, -9.0), var=900.0)
    a = NBOPlanner(model).plan(belief)
    b = NBOPlanner(model).plan(belief)
    assert np.array_equal(a.controls, b.controls) and a.cost == b.cost
    assert np.all(np.abs(a.controls[:, 0]) <= model.max_accel + 1e-12)
    assert np.all(np.abs(a.controls[:, 1]) <= model.max_bank + 1e-12)
    # the reported cost is the cost of the reported controls
    assert model.problem(belief).cost(a.controls[None])[0] == pytest.approx(a.cost, rel=1e-12)


def test_warm_start_is_never_lost():
    model = CostModel.from_config(_cfg())
    belief = _belief((400.0, 400.0), var=2500.0)
    warm = np.tile([0.5, 0.2], (model.horizon, 1))
    res = NBOPlanner(model).plan(belief, warm)
    assert res.cost <= model.problem(belief).cost(warm[None])[0] + 1e-9


def test_slsqp_baseline_returns_a_feasible_plan_no_worse_than_its_start():
    model = CostModel.from_config(_cfg())
    belief = _belief((200.0, 100.0), target_v=(5.0, 5.0))
    warm = np.zeros((model.horizon, 2))
    res = SLSQPPlanner(model).plan(belief, warm)
    assert np.all(np.abs(res.controls[:, 1]) <= model.max_bank + 1e-9)
    assert res.cost <= model.problem(belief).cost(warm[None])[0] * (1 + 1e-9)


def test_population_larger_than_the_seeds_is_filled_and_still_deterministic():
    from guidance.planner.nbo import SearchSettings

    model = CostModel.from_config(_cfg())
    belief = _belief((250.0, -150.0), var=900.0)
    st = SearchSettings(population=160, random_members=0, generations=5)   # > 88 seeds
    a, b = NBOPlanner(model, st).plan(belief), NBOPlanner(model, st).plan(belief)
    assert np.array_equal(a.controls, b.controls)
    assert a.n_evals >= 160                                  # the whole population was scored
    assert a.cost <= _brute_force(model, belief) * (1 + 1e-9)


def test_the_distinct_best_rows_are_np_uniques_sorted_by_cost():
    """``_distinct_best`` against its definition: np.unique's distinct rows, sorted by cost
    (stably, so ties among distinct rows fall in np.unique's lexicographic order)."""
    from guidance.planner.nbo import _distinct_best

    rng = np.random.default_rng(7)
    for _ in range(200):
        x = rng.choice([-1.0, -0.5, 0.0, 0.5, 1.0], size=(rng.integers(2, 40), 3, 2))
        x[rng.integers(0, len(x), 5)] = x[rng.integers(0, len(x), 5)]     # duplicates
        f = rng.choice([1.0, 2.0, 3.0], size=len(x))                          # cost ties
        f = np.array([f[np.flatnonzero((x == row).all(axis=(1, 2)))[0]] for row in x])
        k = int(rng.integers(1, len(x) + 1))
        _, first = np.unique(x.reshape(len(x), -1), axis=0, return_index=True)
        want = first[np.argsort(f[first], kind="stable")[:k]]
        got_x, got_f = _distinct_best(x, f, k)
        assert np.array_equal(got_x, x[want]) and np.array_equal(got_f, f[want])


def test_the_step_with_the_headings_cosine_and_sine_is_the_step():
    from guidance.models.kinematics import uav_step, uav_step_cs

    rng = np.random.default_rng(2)
    for _ in range(100):
        n, e, hd, a, b = rng.uniform(-500, 500), rng.uniform(-500, 500), rng.uniform(-9, 9), \
            rng.uniform(-2, 2), rng.uniform(-0.6, 0.6)
        v, wn, we, k = rng.uniform(15, 26), rng.uniform(-8, 8), rng.uniform(-8, 8), \
            rng.uniform(0.8, 1.2)
        assert uav_step_cs(n, e, v, hd, math.cos(hd), math.sin(hd), a, b, 2.0, 16.0, 25.0,
                           wn, we, k) == uav_step(n, e, v, hd, a, b, 2.0, 16.0, 25.0, wn, we, k)
