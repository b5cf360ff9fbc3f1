"""``guidance bench planner``: our NBO planner against the SLSQP baseline, side by side.

The corpus is a fixed, seeded set of belief states taken at plan time from short in-process
runs (``run_mission`` with an observer that keeps every plan's belief and warm start) over
both modes, one and two targets, the paper's three altitudes and three burn ratios, each with
the previous plan advanced to now (the warm start the planner gets in flight) and a reference
optimum found offline with a large differential-evolution budget. It is stored in
``guidance/data/bench_corpus.json`` and rebuilt with ``guidance bench planner
--rebuild-corpus`` (``build_corpus``, ``save_corpus``).

At bench time (``run_bench``) the stored reference controls are evaluated again with this
machine's cost (``Problem.cost``) and that value is the reference cost of every ratio, so a
stale file cannot flatter either planner; a state whose stored cost differs by more than
``1e-6`` relative is reported. Each planner is called once untimed (JIT and cache warm-up),
then timed with ``time.perf_counter`` over a few repeats, single process; the median is the
state's time. Every figure is per state, then summarised (median, p95, p99, max) over the
corpus and over its groups (targets, altitude, in or out of view, mode).
"""

from __future__ import annotations

import gc
import itertools
import json
import math
import os
import sys
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from guidance.config import Config, config_from_dict, frames_per_step
from guidance.models.camera import CameraGeometry, in_fov
from guidance.planner import Belief, CostModel, NBOPlanner, SLSQPPlanner

CORPUS_PATH = Path(__file__).parent / "data" / "bench_corpus.json"
CORPUS_VERSION = 1

# the corpus grid (SPEC, "burn ratios" and "altitude"; both modes; one and two targets)
MODES = ("robust", "paper")
N_TARGETS = (1, 2)
ALTITUDES_M = (200.0, 500.0, 1000.0)
LAMBDA1 = 1.0
LAMBDA2S = (0.0, 5.0, 15.0)
DURATION_S = 120.0           # shortened runs: 30 plans each, states spread over the run

# the reference optimum (guidance.planner.reference.reference_optimum), best of the seeds
REF_POPSIZE, REF_MAXITER, REF_SEEDS = 40, 400, (0, 1)

REL_TOL_REF = 1e-6           # re-evaluated vs stored reference cost
N_CANDIDATES = 2048          # batch of random control sequences for candidates_per_s
N_THROUGHPUT_STATES = 6
THROUGHPUT_SEED = 20240

SPEC_KEYS = ("n_states", "plan_ms_median", "plan_ms_p99", "plan_ms_median_1target",
             "plan_ms_median_2targets", "baseline_ms_median", "speedup_median",
             "cost_ratio_median", "cost_ratio_p95", "baseline_cost_ratio_median",
             "candidates_per_s")

Log = Callable[[str], None]


def _stderr(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


class _Progress:
    """``label done/total`` on stderr: rewritten in place on a terminal, every 10 % otherwise."""

    def __init__(self, label: str, total: int, log: Log | None):
        self.label, self.total, self.log = label, total, log
        self.t0 = time.perf_counter()
        self.tty = log is _stderr and sys.stderr.isatty()
        self._next = 0

    def update(self, done: int) -> None:
        if self.log is None:
            return
        elapsed = time.perf_counter() - self.t0
        eta = elapsed / done * (self.total - done) if done else float("nan")
        msg = f"{self.label}: {done}/{self.total} ({elapsed:.0f} s, eta {eta:.0f} s)"
        if self.tty:
            end = "\n" if done >= self.total else ""
            print("\r" + msg, end=end, file=sys.stderr, flush=True)
        elif done >= self._next or done >= self.total:
            self.log(msg)
            self._next = done + max(1, self.total // 10)


@dataclass(frozen=True)
class BenchState:
    """One corpus entry: a belief at plan time, its warm start and the stored reference."""

    id: str
    cfg: Config
    belief: Belief
    warm_start: np.ndarray | None        # (H, 2) or None (the first plan of a run)
    ref_cost: float                      # as stored; re-evaluated at bench time
    ref_controls: np.ndarray             # (H, 2)
    in_view: bool                        # every track mean in view at plan time, wings level

    @property
    def n_targets(self) -> int:
        return self.belief.track_means.shape[0]

    @property
    def altitude_m(self) -> float:
        return self.cfg.scenario.altitude_m

    @property
    def mode(self) -> str:
        return self.cfg.mode


# --------------------------------------------------------------------------- the corpus

def corpus_configs() -> list[tuple[str, Config]]:
    """The grid of (label, config) the corpus is drawn from, in a fixed order."""
    out = []
    for mode, n, alt, l2 in itertools.product(MODES, N_TARGETS, ALTITUDES_M, LAMBDA2S):
        label = f"{mode}-n{n}-alt{alt:g}-l{LAMBDA1:g}:{l2:g}"
        cfg = config_from_dict({
            "mode": mode,
            "scenario": {"n_targets": n, "altitude_m": alt, "duration_s": DURATION_S},
            "planner": {"lambda1": LAMBDA1, "lambda2": l2},
        })
        out.append((label, cfg))
    return out


def config_seed(label: str) -> int:
    """The run seed of one configuration: a hash of its label (stable under reordering)."""
    return zlib.crc32(label.encode()) % 1_000_000


def cost_model(cfg: Config) -> CostModel:
    return CostModel.from_config(cfg, frames_per_step=frames_per_step(cfg))


def means_in_view(cfg: Config, belief: Belief) -> np.ndarray:
    """(n_t,) bool: each track mean in the wings-level footprint of the UAV's pose."""
    cam = cfg.camera
    geo = CameraGeometry.from_sensor(cam.sensor_width_mm, cam.sensor_height_mm,
                                     cam.focal_length_mm)
    n, e, _, hd = belief.uav
    alt = cfg.scenario.altitude_m
    return np.array([bool(in_fov(m[0] - n, m[1] - e, alt, 0.0, 0.0, hd, geo.tan_half_w,
                                 geo.tan_half_h)) for m in belief.track_means])


def collect_states(n_states_min: int = 200) -> list[dict]:
    """Belief states (JSON-ready dicts, no reference yet) spread over one run per config."""
    from guidance.mission import run_mission

    grid = corpus_configs()
    per_config = math.ceil(n_states_min / len(grid))
    states = []
    for label, cfg in grid:
        seed = config_seed(label)
        plans = []
        run_mission(cfg, seed, observer=plans.append)
        n_plans = len(plans)
        if per_config > n_plans:
            raise ValueError(f"n_states_min: at most {n_plans * len(grid)} with runs of "
                             f"{DURATION_S:g} s, got {n_states_min}")
        # evenly spread over the run, clear of both ends: (j + 1/2) n_plans / per_config
        picks = [int((j + 0.5) * n_plans / per_config) for j in range(per_config)]
        for p in picks:
            belief, warm = plans[p].belief, plans[p].warm_start
            seen = means_in_view(cfg, belief)
            states.append({
                "id": f"{label}#p{p:02d}",
                "config_label": label,
                "seed": seed,
                "plan_index": p,
                "t_s": p * cfg.planner.replan_period_s,
                "config": cfg.to_dict(),
                "uav": belief.uav.tolist(),
                "track_means": belief.track_means.tolist(),
                "track_covs": belief.track_covs.tolist(),
                "warm_start": None if warm is None else np.asarray(warm).tolist(),
                "in_view": bool(seen.all()),
                "n_in_view": int(seen.sum()),
            })
    return states


def _reference_task(task):
    """Pool worker: (state index, seed, cost, controls) of one reference search."""
    from guidance.planner.reference import reference_optimum

    i, seed, cfg_dict, uav, means, covs, popsize, maxiter = task
    model = cost_model(config_from_dict(cfg_dict))
    cost, controls = reference_optimum(model, Belief(uav, means, covs), seed=seed,
                                       popsize=popsize, maxiter=maxiter)
    return i, seed, float(cost), np.asarray(controls).tolist()


def build_corpus(n_states_min: int = 200, processes: int | None = None,
                 log: Log | None = _stderr, popsize: int = REF_POPSIZE,
                 maxiter: int = REF_MAXITER, seeds: Sequence[int] = REF_SEEDS) -> dict:
    """The corpus document: states from ``collect_states`` with their reference optima.

    The reference searches (one per state and seed) run in a ``multiprocessing.Pool`` of
    ``processes`` workers (all cores by default); the best of the seeds is kept. Slow: minutes.
    """
    import multiprocessing

    t0 = time.perf_counter()
    states = collect_states(n_states_min)
    if log:
        log(f"corpus: {len(states)} states from {len(corpus_configs())} runs "
            f"({time.perf_counter() - t0:.1f} s); reference searches next")
    tasks = [(i, s, st["config"], st["uav"], st["track_means"], st["track_covs"], popsize,
              maxiter) for i, st in enumerate(states) for s in seeds]
    # largest first (two targets cost about twice as much) for an even finish across workers
    tasks.sort(key=lambda t: -len(t[4]))
    found: dict[int, dict[int, tuple[float, list]]] = {i: {} for i in range(len(states))}
    processes = processes or os.cpu_count() or 1
    progress = _Progress("reference", len(tasks), log)
    with multiprocessing.Pool(processes) as pool:
        for done, (i, seed, cost, controls) in enumerate(
                pool.imap_unordered(_reference_task, tasks, chunksize=1), start=1):
            found[i][seed] = (cost, controls)
            progress.update(done)
    for i, st in enumerate(states):
        by_seed = found[i]
        best = min(seeds, key=lambda s: by_seed[s][0])
        st["reference"] = {"cost": by_seed[best][0], "controls": by_seed[best][1],
                           "seed": best, "costs_by_seed": [by_seed[s][0] for s in seeds]}
    meta = {
        "version": CORPUS_VERSION,
        "built_by": "guidance bench planner --rebuild-corpus",
        "runs": {"duration_s": DURATION_S, "modes": list(MODES), "n_targets": list(N_TARGETS),
                 "altitudes_m": list(ALTITUDES_M), "lambda1": LAMBDA1,
                 "lambda2s": list(LAMBDA2S),
                 "seed": "zlib.crc32(config label) % 1000000, one run per configuration",
                 "states_per_run": math.ceil(n_states_min / len(corpus_configs())),
                 "picks": "plan index int((j + 1/2) n_plans / states_per_run)"},
        "reference": {"function": "guidance.planner.reference.reference_optimum",
                      "popsize": popsize, "maxiter": maxiter, "seeds": list(seeds),
                      "rule": "best of the seeds (lowest cost)"},
        "in_view": "every track mean inside the wings-level footprint of the UAV pose "
                   "(guidance.models.camera.in_fov, roll 0, pitch 0)",
        "n_states": len(states),
    }
    return {"meta": meta, "states": states}


def save_corpus(doc: dict, path: str | Path = CORPUS_PATH) -> None:
    """Write the corpus as JSON, one state per line (readable diffs), floats round-trip."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["{", f'"meta": {json.dumps(doc["meta"], indent=1)},', '"states": [']
    rows = [json.dumps(st, separators=(",", ":")) for st in doc["states"]]
    lines.append(",\n".join(rows))
    lines.append("]}")
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    tmp.replace(path)


def _read(path: str | Path) -> dict:
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the bench corpus ({exc.strerror}); build it "
                         "with `guidance bench planner --rebuild-corpus`") from None
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not a valid corpus ({exc.msg}); rebuild it with "
                         "`guidance bench planner --rebuild-corpus`") from None
    if doc.get("meta", {}).get("version") != CORPUS_VERSION:
        raise ValueError(f"{path}: corpus version {doc.get('meta', {}).get('version')!r}, "
                         f"this code reads {CORPUS_VERSION}; rebuild it")
    return doc


def corpus_meta(path: str | Path = CORPUS_PATH) -> dict:
    return _read(path)["meta"]


def load_corpus(path: str | Path = CORPUS_PATH) -> list[BenchState]:
    """The stored corpus as ``BenchState`` objects (configs checked by the strict loader)."""
    out = []
    for st in _read(path)["states"]:
        try:
            cfg = config_from_dict(st["config"])
        except ValueError as exc:
            raise ValueError(f"{path}: state {st['id']}: {exc}; the corpus predates the "
                             "current configuration, rebuild it") from None
        warm = st["warm_start"]
        out.append(BenchState(
            id=st["id"], cfg=cfg,
            belief=Belief(np.array(st["uav"]), np.array(st["track_means"]),
                          np.array(st["track_covs"])),
            warm_start=None if warm is None else np.array(warm),
            ref_cost=float(st["reference"]["cost"]),
            ref_controls=np.array(st["reference"]["controls"]),
            in_view=bool(st["in_view"])))
    return out


# --------------------------------------------------------------------------- the bench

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
            log: Log | None = _stderr) -> tuple[list[dict], dict]:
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
    progress = _Progress("bench", len(states), log)
    for done, st in enumerate(states, start=1):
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
        progress.update(done)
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


def _q(x, p) -> float:
    return float(np.percentile(np.asarray(x, dtype=float), p))


def _group_stats(rows: list[dict]) -> dict:
    om = [r["ours_ms"] for r in rows]
    bm = [r["baseline_ms"] for r in rows]
    orat = [r["ours_ratio"] for r in rows]
    brat = [r["baseline_ratio"] for r in rows]
    return {
        "n": len(rows),
        "ours_ms_median": _q(om, 50), "ours_ms_p99": _q(om, 99),
        "baseline_ms_median": _q(bm, 50), "baseline_ms_p99": _q(bm, 99),
        "speedup_median": _q([r["speedup"] for r in rows], 50),
        "ours_ratio_median": _q(orat, 50), "ours_ratio_p95": _q(orat, 95),
        "ours_ratio_max": float(max(orat)),
        "baseline_ratio_median": _q(brat, 50), "baseline_ratio_p95": _q(brat, 95),
        "baseline_ratio_max": float(max(brat)),
        "ours_better_pct": 100.0 * float(np.mean(
            [r["ours_cost"] < r["baseline_cost"] - 1e-9 * abs(r["baseline_cost"])
             for r in rows])),
    }


GROUPS = (
    ("all", lambda r: True),
    ("1 target", lambda r: r["n_targets"] == 1),
    ("2 targets", lambda r: r["n_targets"] == 2),
    ("alt 200 m", lambda r: r["altitude_m"] == 200.0),
    ("alt 500 m", lambda r: r["altitude_m"] == 500.0),
    ("alt 1000 m", lambda r: r["altitude_m"] == 1000.0),
    ("in view", lambda r: r["in_view"]),
    ("out of view", lambda r: not r["in_view"]),
    ("mode robust", lambda r: r["mode"] == "robust"),
    ("mode paper", lambda r: r["mode"] == "paper"),
)


def summarise(rows: list[dict], throughput: dict) -> dict:
    """The bench's output: the SPEC keys first, then groups and the worst states."""
    one = [r["ours_ms"] for r in rows if r["n_targets"] == 1]
    two = [r["ours_ms"] for r in rows if r["n_targets"] >= 2]
    allg = _group_stats(rows)
    out = {
        "n_states": len(rows),
        "plan_ms_median": allg["ours_ms_median"],
        "plan_ms_p99": allg["ours_ms_p99"],
        "plan_ms_median_1target": _q(one, 50) if one else None,
        "plan_ms_median_2targets": _q(two, 50) if two else None,
        "baseline_ms_median": allg["baseline_ms_median"],
        "speedup_median": allg["speedup_median"],
        "cost_ratio_median": allg["ours_ratio_median"],
        "cost_ratio_p95": allg["ours_ratio_p95"],
        "baseline_cost_ratio_median": allg["baseline_ratio_median"],
        "candidates_per_s": throughput["candidates_per_s"],
    }
    out.update({
        "baseline_ms_p99": allg["baseline_ms_p99"],
        "cost_ratio_max": allg["ours_ratio_max"],
        "baseline_cost_ratio_p95": allg["baseline_ratio_p95"],
        "baseline_cost_ratio_max": allg["baseline_ratio_max"],
        "ours_better_than_baseline_pct": allg["ours_better_pct"],
        "ours_below_reference": int(sum(r["ours_ratio"] < 1.0 - 1e-9 for r in rows)),
        "plan_evals_median": _q([r["ours_evals"] for r in rows], 50),
        "baseline_evals_median": _q([r["baseline_evals"] for r in rows], 50),
        "n_in_view": int(sum(r["in_view"] for r in rows)),
        "n_out_of_view": int(sum(not r["in_view"] for r in rows)),
    })
    out.update({k: v for k, v in throughput.items() if k != "candidates_per_s"})
    groups = {}
    for name, pred in GROUPS:
        sel = [r for r in rows if pred(r)]
        if sel:
            groups[name] = _group_stats(sel)
    out["groups"] = groups
    worst = sorted(rows, key=lambda r: -r["ours_ratio"])[:5]
    out["worst_states"] = [{k: r[k] for k in ("id", "in_view", "ours_ratio", "baseline_ratio",
                                              "ours_cost", "ref_cost")} for r in worst]
    return out


def run_bench(corpus: Sequence[BenchState], repeats: int = 5, baseline_repeats: int = 5,
              log: Log | None = _stderr) -> dict:
    """Bench both planners on ``corpus``; the summary dict (SPEC keys and more)."""
    t0 = time.perf_counter()
    rows, thr = measure(corpus, repeats=repeats, baseline_repeats=baseline_repeats, log=log)
    out = summarise(rows, thr)
    out["repeats"], out["baseline_repeats"] = repeats, baseline_repeats
    out["bench_s"] = time.perf_counter() - t0
    return out


def _ratio(x: float) -> str:
    """A cost ratio in 7 characters: 3 decimals near 1, fewer digits when far off."""
    if x < 10:
        return f"{x:7.3f}"
    if x < 1000:
        return f"{x:7.1f}"
    return f"{x:7.1e}"


def format_table(summary: dict, meta: dict | None = None) -> str:
    """The side-by-side table for a terminal."""
    lines = [f"guidance bench planner: {summary['n_states']} belief states "
             f"({summary['n_in_view']} in view, {summary['n_out_of_view']} out of view)",
             "ours = NBOPlanner (guidance.planner.nbo); baseline = SLSQPPlanner, warm-started"]
    if meta:
        r = meta["reference"]
        lines.append(f"reference = differential evolution, popsize {r['popsize']}, maxiter "
                     f"{r['maxiter']}, best of seeds {', '.join(map(str, r['seeds']))};")
        lines.append("  its stored plans re-evaluated with this machine's cost")
    groups = summary["groups"]
    lines.append("")
    lines.append(f"{'plan time, ms':18}|{'ours':^17}|{'baseline':^17}|")
    hdr = (f"{'group':12} {'n':>4} |{'median':>8}{'p99':>8} |{'median':>8}{'p99':>8} |"
           f"{'speedup':>9}")
    lines += [hdr, "-" * len(hdr)]
    for name, g in groups.items():
        lines.append(f"{name:12} {g['n']:>4} |{g['ours_ms_median']:8.2f}{g['ours_ms_p99']:8.2f} |"
                     f"{g['baseline_ms_median']:8.2f}{g['baseline_ms_p99']:8.2f} |"
                     f"{g['speedup_median']:8.2f}x")
    lines.append("")
    lines.append(f"{'cost / reference':18}|{'ours':^25}|{'baseline':^25}|")
    hdr = (f"{'group':12} {'n':>4} |{'median':>8}{'p95':>8}{'max':>8} |"
           f"{'median':>8}{'p95':>8}{'max':>8} |{'ours<base':>10}")
    lines += [hdr, "-" * len(hdr)]
    for name, g in groups.items():
        r_o = "".join(" " + _ratio(g[f"ours_ratio_{k}"]) for k in ("median", "p95", "max"))
        r_b = "".join(" " + _ratio(g[f"baseline_ratio_{k}"]) for k in ("median", "p95", "max"))
        lines.append(f"{name:12} {g['n']:>4} |{r_o} |{r_b} |{g['ours_better_pct']:9.0f}%")
    lines.append("")
    lines.append("speedup: median over states of baseline ms / ours ms")
    lines.append("ours<base: states where ours found a strictly cheaper plan than the baseline")
    c1, c2 = summary.get("candidates_per_s_1target"), summary.get("candidates_per_s_2targets")
    extra = [f"{lab} {c:,.0f}" for lab, c in (("1 target", c1), ("2 targets", c2)) if c]
    lines.append(f"candidates/s (Problem.cost, batches of {N_CANDIDATES}, one core): "
                 f"{summary['candidates_per_s']:,.0f}"
                 + (f" ({', '.join(extra)})" if extra else ""))
    lines.append(f"cost evaluations per plan (median): ours {summary['plan_evals_median']:,.0f}, "
                 f"baseline {summary['baseline_evals_median']:,.0f}")
    lines.append(f"ours below the reference (ratio < 1): {summary['ours_below_reference']} "
                 f"states; stale stored references: {summary['ref_stale_states']}; "
                 f"non-deterministic plans: {summary['nondeterministic_states']}")
    lines.append("worst states for ours (cost / reference):")
    for w in summary["worst_states"]:
        lines.append(f"  {w['id']:30} {'in view' if w['in_view'] else 'out of view':12} "
                     f"ours {_ratio(w['ours_ratio'])}  baseline {_ratio(w['baseline_ratio'])}")
    return "\n".join(lines)
