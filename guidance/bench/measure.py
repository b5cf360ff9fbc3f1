"""The planner bench's measurement: both planners on every corpus state, timed and costed.

For each state (``measure``) the stored reference controls are evaluated again with this
machine's cost (``Problem.cost``) and that value is the reference cost of every ratio, so a
stale file cannot flatter either planner; a state whose stored cost differs by more than
``REL_TOL_REF`` relative is reported. Each planner is called once untimed (JIT and cache
warm-up), then timed with ``time.perf_counter`` over a few repeats, single process, the
garbage collector off; the median is the state's time. ``candidates_per_s``: the throughput
of ``Problem.cost`` on batches of ``N_CANDIDATES`` random control sequences, one core.
"""

from __future__ import annotations

import gc
import json
import time
from collections.abc import Sequence

import numpy as np

from guidance.bench.corpus import BenchState, Log, cost_model, stderr_log
from guidance.config import Config
from guidance.experiment.progress import Progress
from guidance.planner import Belief, NBOPlanner, SLSQPPlanner

REL_TOL_REF = 1e-6           # re-evaluated vs stored reference cost
N_CANDIDATES = 2048          # batch of random control sequences for candidates_per_s
N_THROUGHPUT_STATES = 6
THROUGHPUT_SEED = 20240


def _timed_plans(planner, belief: Belief, warm, repeats: int):
    """Median wall time (ms) of ``repeats`` plans after one untimed call; all plans equal?"""
    first = planner.plan(belief, warm)                  # untimed: JIT and cache warm-up
    times, same = [], True
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = planner.plan(belief, warm)
            times.append(time.perf_counter() - t0)
            same &= bool(np.array_equal(res.controls, first.controls))
    finally:
        if gc_was:
            gc.enable()
    return float(np.median(times)) * 1e3, first, same


def _candidates_per_s(states: Sequence[BenchState], models: dict, repeats: int = 5) -> dict:
    """Throughput of ``Problem.cost`` on batches of random sequences, one core."""
    picks = sorted({int(round(x)) for x in
                    np.linspace(0, len(states) - 1, min(N_THROUGHPUT_STATES, len(states)))})
    evals, secs = {1: 0, 2: 0}, {1: 0.0, 2: 0.0}
    for j, i in enumerate(picks):
        st = states[i]
        model = models[_model_key(st.cfg)]
        rng = np.random.default_rng(THROUGHPUT_SEED + j)
        u = rng.uniform(model.lower, model.upper, size=(N_CANDIDATES, model.horizon, 2))
        problem = model.problem(st.belief)
        problem.cost(u)                                  # warm-up
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            problem.cost(u)
            times.append(time.perf_counter() - t0)
        k = min(st.n_targets, 2)
        evals[k] += N_CANDIDATES
        secs[k] += float(np.median(times))
    total = sum(evals.values()) / sum(secs.values())
    return {"candidates_per_s": total,
            "candidates_per_s_1target": evals[1] / secs[1] if secs[1] else None,
            "candidates_per_s_2targets": evals[2] / secs[2] if secs[2] else None,
            "candidates_states": len(picks)}


def _model_key(cfg: Config) -> str:
    return json.dumps(cfg.to_dict(), sort_keys=True)


def measure(states: Sequence[BenchState], repeats: int = 5, baseline_repeats: int = 5,
            log: Log | None = stderr_log) -> tuple[list[dict], dict]:
    """Per-state rows (times, costs, ratios) and the throughput figures."""
    if not states:
        raise ValueError("corpus: no states to bench")
    if repeats < 1 or baseline_repeats < 1:
        raise ValueError(f"repeats: must be >= 1, got {repeats}, {baseline_repeats}")
    models, planners = {}, {}
    for st in states:
        key = _model_key(st.cfg)
        if key not in models:
            models[key] = cost_model(st.cfg)
            planners[key] = (NBOPlanner(models[key]), SLSQPPlanner(models[key]))
    rows, stale = [], []
    progress = Progress(len(states), prefix="bench", unit="state") if log else None
    for st in states:
        key = _model_key(st.cfg)
        ours, base = planners[key]
        problem = models[key].problem(st.belief)
        ref = float(problem.cost(st.ref_controls[None])[0])      # this machine's cost
        rel = abs(ref - st.ref_cost) / max(abs(st.ref_cost), 1e-300)
        if rel > REL_TOL_REF:
            stale.append((st.id, st.ref_cost, ref, rel))
        ours_ms, ours_res, ours_same = _timed_plans(ours, st.belief, st.warm_start, repeats)
        base_ms, base_res, base_same = _timed_plans(base, st.belief, st.warm_start,
                                                    baseline_repeats)
        c_ours = float(problem.cost(ours_res.controls[None])[0])
        c_base = float(problem.cost(base_res.controls[None])[0])
        c_warm = (float(problem.cost(st.warm_start[None])[0])
                  if st.warm_start is not None else None)
        rows.append({
            "id": st.id, "n_targets": st.n_targets, "altitude_m": st.altitude_m,
            "mode": st.mode, "lambda2": st.cfg.planner.lambda2, "in_view": st.in_view,
            "ours_ms": ours_ms, "baseline_ms": base_ms, "speedup": base_ms / ours_ms,
            "ref_cost": ref, "ref_cost_stored": st.ref_cost, "ours_cost": c_ours,
            "baseline_cost": c_base, "warm_cost": c_warm,
            "ours_ratio": c_ours / ref, "baseline_ratio": c_base / ref,
            "ours_evals": ours_res.n_evals, "baseline_evals": base_res.n_evals,
            "ours_deterministic": ours_same, "baseline_deterministic": base_same,
        })
        if progress:
            progress.update(1)
    if progress:
        progress.close()
    if stale and log:
        worst = max(stale, key=lambda s: s[3])
        log(f"warning: {len(stale)} of {len(states)} stored reference costs differ from this "
            f"machine's cost by more than {REL_TOL_REF:g} relative (worst {worst[0]}: stored "
            f"{worst[1]:.6g}, now {worst[2]:.6g}); the re-evaluated costs are used. Rebuild "
            "with `guidance bench planner --rebuild-corpus`")
    nondet = [r["id"] for r in rows if not r["ours_deterministic"]]
    if nondet and log:
        log(f"warning: our planner returned different plans on repeats for {len(nondet)} "
            f"states (first {nondet[0]}); it is meant to be deterministic")
    thr = _candidates_per_s(states, models)
    thr["ref_stale_states"] = len(stale)
    thr["nondeterministic_states"] = len(nondet)
    return rows, thr
