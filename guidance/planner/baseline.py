"""The baseline: scipy SLSQP from a single warm start, the analogue of the paper's fmincon.

A gradient method (finite-difference gradients) on the same cost of equation 6. Where the
target is out of view the cost is flat and where the footprint's edge crosses it the cost
jumps, so SLSQP stops where it started or in the nearest basin: this is the behaviour the
paper reports (local minima) and the yardstick of ``guidance bench planner``.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from guidance.planner.problem import Belief, CostModel
from guidance.planner.result import PlanResult


class SLSQPPlanner:
    """``plan(belief, warm_start)``: SLSQP from the warm start (zeros when there is none)."""

    name = "slsqp"

    def __init__(self, model: CostModel, maxiter: int = 100):
        self.model = model
        self.maxiter = maxiter
        self._scale = np.array([model.max_accel, model.max_bank])

    def plan(self, belief: Belief, warm_start: np.ndarray | None = None) -> PlanResult:
        problem = self.model.problem(belief)
        h = self.model.horizon
        x0 = np.zeros((h, 2)) if warm_start is None else np.clip(warm_start / self._scale, -1, 1)
        # normalise the cost by its value at the start so SLSQP's tolerances mean the same
        # thing for costs of 10^2 and of 10^8
        f0 = max(abs(float(problem.cost((x0 * self._scale)[None])[0])), 1e-9)

        def fun(xf: np.ndarray) -> float:
            return float(problem.cost((xf.reshape(1, h, 2)) * self._scale)[0]) / f0

        res = minimize(fun, x0.ravel(), method="SLSQP", bounds=[(-1.0, 1.0)] * (2 * h),
                       options={"maxiter": self.maxiter})
        x = np.clip(res.x.reshape(h, 2), -1, 1)
        controls = x * self._scale
        cost, traj, traces = problem.rollout(controls)
        return PlanResult(bool(res.success), cost, controls, traj, traces, problem.n_evals,
                          str(res.message))
