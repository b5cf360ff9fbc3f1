"""A large-budget reference optimum for the benchmark: differential evolution, then a polish.

Out of any timed part. scipy's ``differential_evolution`` (vectorised, Sobol initial
population, fixed seed) over the normalised 2H controls, followed by a fine compass search
from its best point, since scipy's own gradient polish cannot move on a piecewise-constant
cost.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import differential_evolution

from guidance.planner.problem import Belief, CostModel


def reference_optimum(model: CostModel, belief: Belief, seed: int = 0, popsize: int = 40,
                      maxiter: int = 300) -> tuple[float, np.ndarray]:
    """(cost, controls (H, 2)) of the best plan DE finds with a large budget."""
    problem = model.problem(belief)
    h = model.horizon
    scale = np.array([model.max_accel, model.max_bank])

    def f(xt: np.ndarray) -> np.ndarray:            # DE vectorised: xt (2H, S)
        return problem.cost(xt.T.reshape(-1, h, 2) * scale)

    res = differential_evolution(f, [(-1.0, 1.0)] * (2 * h), popsize=popsize, maxiter=maxiter,
                                 tol=0.0, atol=0.0, seed=seed, init="sobol", polish=False,
                                 vectorized=True, updating="deferred", mutation=(0.5, 1.0),
                                 recombination=0.9)
    x, fx = res.x.reshape(h, 2), float(res.fun)
    delta = 0.05
    eye = np.eye(2 * h).reshape(2 * h, h, 2)
    dirs = np.concatenate([eye, -eye])
    while delta > 1e-3:
        cand = np.clip(x[None] + delta * dirs, -1, 1)
        fc = problem.cost(cand * scale)
        j = int(np.argmin(fc))
        if fc[j] < fx:
            x, fx = cand[j], float(fc[j])
        else:
            delta *= 0.5
    return fx, x * scale
