"""The NBO optimiser: a global search over the 2H-variable bounded problem, then a polish.

The paper's fmincon got stuck in local minima: the cost of equation 6 is flat where a target
is out of view and jumps where the footprint's edge crosses it (in ``paper`` mode a nominal
target at the footprint's edge is a needle a degree of bank wide), so a gradient method
started in the wrong basin stays there. This optimiser does not follow gradients:

1. Seeds, evaluated in one batch: a lattice of bank profiles (the bank held over blocks of
   the horizon, a few levels each) crossed with constant accelerations; for every target a
   pursuit seed (turn towards its nominal position, bank-limited) at each acceleration; and
   the previous plan advanced to now (the warm start).
2. Differential evolution (current-to-best/1/bin) from the best distinct seeds plus a few
   fixed uniform random members (diversity: the seeds alone cluster in one basin), the whole
   generation evaluated in one call of the batched cost kernel, inside one compiled loop;
   it stops after ``stall_generations`` without progress.
   Recombining the per-step controls of different plans is what finds the coordinated
   bank reversals (the bank points the body-fixed camera) that single-coordinate moves miss.
3. A batched compass search from the best point: +-delta on each coordinate, delta halved
   when nothing improves.

Deterministic: the evolution's random draws are made once, from ``planner.seed``, when the
planner is built, so the same belief and warm start give the same plan, on any machine.
The compiled loops let go of the interpreter's lock (``nogil``): the daemon plans on a thread
of its own while its loop goes on streaming setpoints.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
from numba import njit

from guidance.models.kinematics import GRAVITY_M_S2, uav_step, uav_step_cs
from guidance.planner import cost as K
from guidance.planner.problem import Belief, CostModel, Problem
from guidance.planner.result import PlanResult

MAX_EXTRA_TARGETS = 3          # more targets than 4 get the 4-target budget


@dataclass(frozen=True)
class SearchSettings:
    """The optimiser's budget; the defaults are what ``guidance bench planner`` measures."""

    bank_levels: tuple = (-1.0, 0.0, 1.0)              # lattice, fractions of the bank limit
    bank_blocks: int = 3                                # bank held over H / blocks steps
    accel_levels: tuple = (-1.0, 0.0, 1.0)              # fractions of the accel limit
    population: int = 48                                # differential evolution
    generations: int = 32                               # with one target
    generations_per_extra_target: int = 28              # two targets: 60
    stall_generations: int = 10                         # stop when the best has not moved
    random_members: int = 16                            # of the population, drawn uniformly
    crossover: float = 0.5
    mutation: tuple = (0.5, 1.0)                        # F drawn per trial in this range
    delta0: float = 0.125                               # compass search, normalised units
    delta_min: float = 1.0 / 64.0
    max_polish_iters: int = 12
    seed: int = 0


class NBOPlanner:
    """``plan(belief, warm_start)`` returns the best control sequence found (``PlanResult``)."""

    name = "nbo"

    def __init__(self, model: CostModel, settings: SearchSettings | None = None):
        self.model = model
        st = self.settings = settings or SearchSettings()
        self._scale = np.array([model.max_accel, model.max_bank])
        self._lattice = _lattice(model.horizon, st)
        rng = np.random.default_rng(st.seed)
        g = st.generations + MAX_EXTRA_TARGETS * st.generations_per_extra_target
        n, d = st.population, 2 * model.horizon
        self._r12 = rng.integers(0, n, size=(g, n, 2))
        self._f = rng.uniform(st.mutation[0], st.mutation[1], size=(g, n))
        self._cross = rng.random((g, n, d)) < st.crossover
        self._cross[np.arange(g)[:, None], np.arange(n)[None], rng.integers(0, d, (g, n))] = True
        self._random = rng.uniform(-1.0, 1.0, size=(n, model.horizon, 2))

    def plan(self, belief: Belief, warm_start: np.ndarray | None = None) -> PlanResult:
        problem = self.model.problem(belief)
        st = self.settings
        seeds = [self._lattice, self._pursuit_seeds(problem)]
        if self.model.tail_steps:         # lookahead: the tail's base law, flown from now
            seeds.append(_base_law(problem, self.model)[None] / self._scale)
        if warm_start is not None:
            seeds.append(np.clip(warm_start / self._scale, -1.0, 1.0)[None])
        x = np.concatenate(seeds)                                 # (n, H, 2) normalised
        f = problem.cost(x * self._scale)
        pop, fpop = _distinct_best(x, f, st.population - st.random_members)
        if len(pop) < st.population:                  # fill up with fixed random members
            extra = self._random[: st.population - len(pop)]
            pop = np.concatenate([pop, extra])
            fpop = np.concatenate([fpop, problem.cost(extra * self._scale)])
        n_t = min(belief.n_tracks, 1 + MAX_EXTRA_TARGETS)
        gens = st.generations + (n_t - 1) * st.generations_per_extra_target
        if gens > 0:
            done = _evolve(pop, fpop, self._scale, self._r12[:gens], self._f[:gens],
                           self._cross[:gens], st.stall_generations, *problem.kernel_args)
            problem.n_evals += st.population * done
        i = int(np.argmin(fpop))
        xb, fb = self._polish(problem, pop[i].copy(), float(fpop[i]))
        controls = xb * self._scale
        cost, traj, traces = problem.rollout(controls)
        return PlanResult(True, cost, controls, traj, traces, problem.n_evals)

    def _pursuit_seeds(self, problem: Problem) -> np.ndarray:
        """Turn towards each target's nominal position, bank-limited, at every accel level."""
        out = [_pursuit(problem, t, a, self.model)
               for t in range(problem.nominal_pos.shape[1]) for a in self.settings.accel_levels]
        return np.array(out).reshape(-1, self.model.horizon, 2)

    def _polish(self, problem: Problem, x: np.ndarray, f: float):
        """Compass search from x (H, 2): all 4H moves of one step size in one batch."""
        st, h = self.settings, self.model.horizon
        eye = np.eye(2 * h).reshape(2 * h, h, 2)
        dirs = np.concatenate([eye, -eye])                       # (4H, H, 2)
        f, n_batches = _compass(x, f, dirs, self._scale, st.delta0, st.delta_min,
                                st.max_polish_iters, *problem.kernel_args)
        problem.n_evals += len(dirs) * n_batches
        return x, f


@njit(cache=True, nogil=True)
def _evolve(pop, fpop, scale, r12, fmut, cross, stall, uav0, wind_ne, nominal_pos, cov0,
            weights, owner, spread, q_mat, q_tail, prm, fuel_v, fuel_level, fuel_banked,
            unit_pts, n_outer, reach_m):
    """Differential evolution, current-to-best/1/bin, on normalised controls in [-1, 1].

    pop (n, H, 2) and fpop (n,) are improved in place over ``r12.shape[0]`` generations;
    r12 (G, n, 2) donor indices, fmut (G, n) mutation factors, cross (G, n, 2H) crossover mask.
    Trial i: v = x_i + F (x_best - x_i) + F (x_r1 - x_r2), crossed with x_i, clipped.
    Stops early after ``stall`` generations without a better best; returns generations run.
    """
    n, h = pop.shape[0], pop.shape[1]
    trial = np.empty((n, h, 2))
    phys = np.empty((n, h, 2))
    ft = np.empty(n)
    no_traj = np.empty((0, h + 1, 4))
    no_trace = np.empty((0, h, cov0.shape[0]))
    f_best = np.min(fpop)
    since = 0
    g = 0
    while g < r12.shape[0] and since < stall:
        best = np.argmin(fpop)
        for i in range(n):
            f = fmut[g, i]
            a, b = r12[g, i, 0], r12[g, i, 1]
            for k in range(h):
                for j in range(2):
                    x = pop[i, k, j]
                    if cross[g, i, 2 * k + j]:
                        x = x + f * (pop[best, k, j] - x) + f * (pop[a, k, j] - pop[b, k, j])
                        x = min(1.0, max(-1.0, x))
                    trial[i, k, j] = x
                    phys[i, k, j] = x * scale[j]
        K.batch_cost(phys, uav0, wind_ne, nominal_pos, cov0, weights, owner, spread, q_mat,
                     q_tail, prm, fuel_v, fuel_level, fuel_banked, unit_pts, n_outer, reach_m,
                     ft, no_traj, no_trace)
        for i in range(n):
            if ft[i] < fpop[i]:
                fpop[i] = ft[i]
                pop[i] = trial[i]
        g += 1
        if np.min(fpop) < f_best - 1e-9 * abs(f_best):
            f_best = np.min(fpop)
            since = 0
        else:
            since += 1
    return g


@njit(cache=True, nogil=True)
def _compass(x, f, dirs, scale, delta0, delta_min, max_iters, uav0, wind_ne, nominal_pos, cov0,
             weights, owner, spread, q_mat, q_tail, prm, fuel_v, fuel_level, fuel_banked,
             unit_pts, n_outer, reach_m):
    """The polish, compiled: from x (H, 2) (improved in place, cost f), the candidates
    ``clip(x + delta d, -1, 1)`` for every direction d of ``dirs (4H, H, 2)`` in one batch;
    the best is taken if it costs less than f (by more than 1e-12 relative), else delta is
    halved; at most ``max_iters`` batches, none once delta < delta_min.
    Returns (f, batches evaluated)."""
    n, h = dirs.shape[0], dirs.shape[1]
    cand = np.empty((n, h, 2))
    phys = np.empty((n, h, 2))
    fc = np.empty(n)
    no_traj = np.empty((0, h + 1, 4))
    no_trace = np.empty((0, h, cov0.shape[0]))
    delta = delta0
    done = 0
    for _ in range(max_iters):
        if delta < delta_min:
            break
        for i in range(n):
            for k in range(h):
                for j in range(2):
                    v = min(1.0, max(-1.0, x[k, j] + delta * dirs[i, k, j]))
                    cand[i, k, j] = v
                    phys[i, k, j] = v * scale[j]
        K.batch_cost(phys, uav0, wind_ne, nominal_pos, cov0, weights, owner, spread, q_mat,
                     q_tail, prm, fuel_v, fuel_level, fuel_banked, unit_pts, n_outer, reach_m,
                     fc, no_traj, no_trace)
        done += 1
        j = np.argmin(fc)
        if fc[j] < f - 1e-12 * abs(f):
            x[:, :] = cand[j]
            f = fc[j]
        else:
            delta *= 0.5
    return f, done


def _lattice(horizon: int, st: SearchSettings) -> np.ndarray:
    """Normalised seeds (n, H, 2): bank levels per block x constant accel levels."""
    blocks = np.array_split(np.arange(horizon), st.bank_blocks)
    out = []
    for banks in itertools.product(st.bank_levels, repeat=len(blocks)):
        profile = np.empty(horizon)
        for blk, b in zip(blocks, banks, strict=True):
            profile[blk] = b
        for a in st.accel_levels:
            out.append(np.column_stack([np.full(horizon, a), profile]))
    return np.array(out)


def _pursuit(problem: Problem, target: int, accel_frac: float, model: CostModel) -> np.ndarray:
    """Normalised sequence (H, 2) turning towards one target's nominal track, bank-limited."""
    n, e, v, hd = (float(x) for x in problem.belief.uav)
    lo, hi = float(model.prm[K.I_MIN_V]), float(model.prm[K.I_MAX_V])
    dt, max_bank, turn = model.step_s, model.max_bank, model.turn_factor
    wind_n, wind_e = (float(w) for w in problem.belief.wind_ne_m_s)
    seq = np.empty((model.horizon, 2))
    for k in range(model.horizon):
        tn, te = problem.nominal_pos[k + 1, target]
        err = math.remainder(math.atan2(te - e, tn - n) - hd, 2.0 * math.pi)
        bank = math.atan(err * v / (turn * GRAVITY_M_S2 * dt))   # turn rate that closes err
        bank = min(max_bank, max(-max_bank, bank))
        seq[k, 0], seq[k, 1] = accel_frac, (bank / max_bank if max_bank > 0 else 0.0)
        n, e, v, hd = uav_step(n, e, v, hd, accel_frac * model.max_accel, bank, dt, lo, hi,
                               wind_n, wind_e, turn)
    return seq


def _base_law(problem: Problem, model: CostModel) -> np.ndarray:
    """Controls (H, 2) of the lookahead tail's base law (``cost.pursuit_control``) flown over
    the horizon: with it among the seeds, a plan costs at most what the law alone would (the
    cost improvement of a rollout)."""
    b = problem.belief
    return _base_law_kernel(b.uav, b.wind_ne_m_s, problem.nominal_pos, problem.cov0,
                            b.track_weights, b.track_owner, model.q_mat, model.prm,
                            model.horizon)


@njit(cache=True, nogil=True)
def _base_law_kernel(uav0, wind_ne, nominal_pos, cov0, weights, owner, q_mat, prm, horizon):
    """``_base_law``, compiled: at each step the aim is the tail's (``cost.aim_row``, the
    traces grown as if unseen), two steps ahead."""
    un, ue, uv, uh = uav0[0], uav0[1], uav0[2], uav0[3]
    dt = prm[K.I_STEP_S]
    f = np.eye(4)
    f[0, 2] = f[1, 3] = dt
    covs = cov0.copy()
    no_spread = np.zeros(cov0.shape[0])
    unfound = np.ones(cov0.shape[0])
    seq = np.empty((horizon, 2))
    for k in range(horizon):
        worst = K.aim_row(covs, weights, owner, unfound, no_spread)
        ia = min(k + 2, horizon)
        ch, sh = math.cos(uh), math.sin(uh)
        seq[k, 0], seq[k, 1] = K.pursuit_control(un, ue, uv, ch, sh, nominal_pos[ia, worst, 0],
                                                 nominal_pos[ia, worst, 1], wind_ne[0],
                                                 wind_ne[1], dt, prm)
        un, ue, uv, uh = uav_step_cs(un, ue, uv, uh, ch, sh, seq[k, 0], seq[k, 1], dt,
                                     prm[K.I_MIN_V], prm[K.I_MAX_V], wind_ne[0], wind_ne[1],
                                     prm[K.I_TURN])
        for t in range(covs.shape[0]):
            covs[t] = f @ covs[t] @ f.T + q_mat
    return seq


def _distinct_best(x: np.ndarray, f: np.ndarray, k: int):
    """The k best rows of x (copies), pairwise distinct: by cost, ties by the rows' values
    in lexicographic order (as sorting ``np.unique``'s rows by cost, stably, would give)."""
    rows = x.reshape(len(x), -1)
    order = np.lexsort(tuple(rows[:, j] for j in range(rows.shape[1] - 1, -1, -1)) + (f,))
    ranked = rows[order]
    first = np.concatenate([[True], np.any(ranked[1:] != ranked[:-1], axis=1)])
    keep = order[first][:k]
    return x[keep].copy(), f[keep].copy()
