"""The NBO optimiser: a global search over the 12-variable bounded problem, then a polish.

The paper's fmincon got stuck in local minima: the cost of equation 6 is flat where a target
is out of view and jumps where the footprint's edge crosses it, so a gradient method started
in the wrong basin stays there. This optimiser does not follow gradients:

1. Seeds, evaluated in one batch: a lattice of bank profiles (the bank held over blocks of
   the horizon, a few levels each) crossed with constant accelerations; for every target a
   pursuit seed (turn at the bank limit towards its nominal position, then hold) at each
   acceleration; and the previous plan advanced to now (the warm start).
2. A batched pattern search (compass search) from the best few distinct seeds: every
   iteration evaluates +-delta along each of the 2H coordinates for all of them at once,
   moves each to its best neighbour, and halves delta where none improves.

Deterministic: no random draws at all, so the same belief gives the same plan anywhere.
"""

from __future__ import annotations

import itertools

import numpy as np

from guidance.planner.problem import Belief, CostModel, Problem
from guidance.planner.result import PlanResult

BANK_LEVELS = (-1.0, -0.5, 0.0, 0.5, 1.0)   # fractions of the bank limit
BANK_BLOCKS = 3                              # bank held over H / 3 steps each
ACCEL_LEVELS = (-1.0, 0.0, 1.0)              # fractions of the acceleration limit
N_POLISH = 3                                 # seeds carried into the pattern search
DELTA0, DELTA_MIN = 0.25, 1.0 / 32.0         # pattern-search steps (normalised units)
MAX_ITERS = 24


class NBOPlanner:
    """``plan(belief, warm_start)`` returns the best control sequence found (``PlanResult``)."""

    name = "nbo"

    def __init__(self, model: CostModel):
        self.model = model
        self._lattice = _lattice(model.horizon)
        self._scale = np.array([model.max_accel, model.max_bank])

    def plan(self, belief: Belief, warm_start: np.ndarray | None = None) -> PlanResult:
        problem = self.model.problem(belief)
        seeds = [self._lattice, self._pursuit_seeds(problem)]
        if warm_start is not None:
            seeds.append(np.clip(warm_start / self._scale, -1.0, 1.0)[None])
        x = np.concatenate(seeds)                                 # (n, H, 2) normalised
        f = problem.cost(x * self._scale)
        x_best, f_best = self._polish(problem, _distinct_best(x, f, N_POLISH))
        i = int(np.argmin(f_best))
        controls = x_best[i] * self._scale
        cost, traj, traces = problem.rollout(controls)
        return PlanResult(True, cost, controls, traj, traces, problem.n_evals)

    def _pursuit_seeds(self, problem: Problem) -> np.ndarray:
        """Turn towards each target's nominal position at the limit, at every accel level."""
        h = self.model.horizon
        out = []
        for t in range(problem.nominal_pos.shape[1]):
            for a in ACCEL_LEVELS:
                out.append(_pursuit(problem, t, a, self.model))
        return np.array(out).reshape(-1, h, 2)

    def _polish(self, problem: Problem, starts: tuple[np.ndarray, np.ndarray]):
        x, f = starts                                            # (m, H, 2), (m,)
        m, h = x.shape[0], x.shape[1]
        delta = np.full(m, DELTA0)
        n_dir = 2 * h * 2
        eye = np.eye(2 * h).reshape(2 * h, h, 2)
        dirs = np.concatenate([eye, -eye])                       # (n_dir, H, 2)
        for _ in range(MAX_ITERS):
            active = delta >= DELTA_MIN
            if not active.any():
                break
            idx = np.flatnonzero(active)
            cand = np.clip(x[idx, None] + delta[idx, None, None, None] * dirs[None], -1, 1)
            fc = problem.cost((cand * self._scale).reshape(-1, h, 2)).reshape(len(idx), n_dir)
            j = np.argmin(fc, axis=1)
            for r, i in enumerate(idx):
                if fc[r, j[r]] < f[i] - 1e-12 * abs(f[i]):
                    x[i], f[i] = cand[r, j[r]], fc[r, j[r]]
                else:
                    delta[i] *= 0.5
        return x, f


def _lattice(horizon: int) -> np.ndarray:
    """Normalised seeds (n, H, 2): bank levels per block x constant accel levels."""
    blocks = np.array_split(np.arange(horizon), BANK_BLOCKS)
    out = []
    for banks in itertools.product(BANK_LEVELS, repeat=len(blocks)):
        profile = np.empty(horizon)
        for blk, b in zip(blocks, banks):
            profile[blk] = b
        for a in ACCEL_LEVELS:
            out.append(np.column_stack([np.full(horizon, a), profile]))
    return np.array(out)


def _pursuit(problem: Problem, target: int, accel_frac: float, model: CostModel) -> np.ndarray:
    """Normalised sequence (H, 2) turning towards one target's nominal track, bank-limited."""
    from guidance.models.kinematics import GRAVITY_M_S2, uav_step

    n, e, v, hd = problem.belief.uav
    lo, hi = model.prm[1], model.prm[2]
    dt = model.step_s
    seq = np.empty((model.horizon, 2))
    for k in range(model.horizon):
        tn, te = problem.nominal_pos[k + 1, target]
        want = np.arctan2(te - e, tn - n)
        err = np.remainder(want - hd + np.pi, 2 * np.pi) - np.pi
        bank = np.arctan(err * v / (GRAVITY_M_S2 * dt))           # turn rate that closes err
        bank = float(np.clip(bank, -model.max_bank, model.max_bank))
        seq[k] = (accel_frac, bank / model.max_bank if model.max_bank > 0 else 0.0)
        n, e, v, hd = uav_step(n, e, v, hd, accel_frac * model.max_accel, bank, dt, lo, hi)
    return seq


def _distinct_best(x: np.ndarray, f: np.ndarray, k: int):
    """The k best rows of x with pairwise distinct first controls (copies)."""
    order = np.argsort(f, kind="stable")
    picked = []
    for i in order:
        if all(np.max(np.abs(x[i] - x[j])) > 1e-9 for j in picked):
            picked.append(i)
        if len(picked) == k:
            break
    return x[picked].copy(), f[picked].copy()
