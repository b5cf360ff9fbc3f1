"""The planner bench's corpus: belief states at plan time, with reference optima, stored.

The corpus is a fixed, seeded set of belief states taken at plan time from short in-process
runs (``run_mission`` with an observer that keeps every plan's belief and warm start) over
both modes, one and two targets, the paper's three altitudes and three burn ratios, each with
the previous plan advanced to now (the warm start the planner gets in flight) and a reference
optimum found offline with a large differential-evolution budget
(``guidance.planner.reference.reference_optimum``, best of two seeds). It is stored in
``guidance/data/bench_corpus.json`` (``save_corpus``, one state per line) and rebuilt with
``guidance bench planner --rebuild-corpus`` (``build_corpus``); ``load_corpus`` reads it back
as ``BenchState`` objects, each configuration through the strict loader.
"""

from __future__ import annotations

import itertools
import json
import os
import sys
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from guidance.config import Config, config_from_dict, frames_per_step
from guidance.experiment.progress import Progress
from guidance.models.camera import CameraGeometry, in_fov
from guidance.planner import Belief, CostModel

CORPUS_PATH = Path(__file__).parent.parent / "data" / "bench_corpus.json"
CORPUS_VERSION = 1

# the corpus grid (SPEC, "burn ratios" and "altitude"; every mode; one and two targets);
# lookahead's ratios are its own (its cost counts 44 s of flight, robust's 12 s)
MODES = ("robust", "paper", "lookahead")
N_TARGETS = (1, 2)
ALTITUDES_M = (200.0, 500.0, 1000.0)
LAMBDA1 = 1.0
LAMBDA2S = {"robust": (0.0, 5.0, 15.0), "paper": (0.0, 5.0, 15.0),
            "lookahead": (0.0, 150.0, 400.0)}
DURATION_S = 120.0           # shortened runs: 30 plans each, states spread over the run
STATES_PER_RUN = 6           # (j + 1/2) / 6 of the way through each run

# the reference optimum (guidance.planner.reference.reference_optimum), best of the seeds
REF_POPSIZE, REF_MAXITER, REF_SEEDS = 40, 400, (0, 1)

Log = Callable[[str], None]


def stderr_log(msg: str) -> None:
    """The bench's default log: a line on standard error."""
    print(msg, file=sys.stderr, flush=True)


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
        return self.belief.n_tracks                  # a ring's rows are one track

    @property
    def altitude_m(self) -> float:
        return self.cfg.scenario.altitude_m

    @property
    def mode(self) -> str:
        return self.cfg.mode



def corpus_configs() -> list[tuple[str, Config]]:
    """The grid of (label, config) the corpus is drawn from, in a fixed order."""
    out = []
    grid = [(m, n, a, l2) for m in MODES
            for n, a, l2 in itertools.product(N_TARGETS, ALTITUDES_M, LAMBDA2S[m])]
    for mode, n, alt, l2 in grid:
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


BELIEF_KEYS = ("uav", "track_means", "track_covs", "track_weights", "track_owner")


def _belief(st: dict) -> Belief:
    """A stored state's belief (weights and owners: a ring's rows; absent: one per track)."""
    opt = (st.get("track_weights"), st.get("track_owner"))
    return Belief(np.array(st["uav"]), np.array(st["track_means"]), np.array(st["track_covs"]),
                  track_weights=None if opt[0] is None else np.array(opt[0]),
                  track_owner=None if opt[1] is None else np.array(opt[1]))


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


def collect_states(per_config: int = STATES_PER_RUN,
                   labels: Sequence[str] | None = None) -> list[dict]:
    """Belief states (JSON-ready dicts, no reference yet) spread over one run per config
    (of those ``labels`` only, if given)."""
    from guidance.mission import run_mission

    grid = [(lab, cfg) for lab, cfg in corpus_configs() if labels is None or lab in labels]
    states = []
    for label, cfg in grid:
        seed = config_seed(label)
        plans = []
        run_mission(cfg, seed, observer=plans.append)
        n_plans = len(plans)
        if per_config > n_plans:
            raise ValueError(f"states per run: at most {n_plans} with runs of "
                             f"{DURATION_S:g} s, got {per_config}")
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
                "track_weights": belief.track_weights.tolist(),
                "track_owner": belief.track_owner.tolist(),
                "warm_start": None if warm is None else np.asarray(warm).tolist(),
                "in_view": bool(seen.all()),
                "n_in_view": int(seen.sum()),
            })
    return states


def _reference_task(task):
    """Pool worker: (state index, seed, cost, controls) of one reference search."""
    from guidance.planner.reference import reference_optimum

    i, seed, cfg_dict, belief, popsize, maxiter = task
    model = cost_model(config_from_dict(cfg_dict))
    cost, controls = reference_optimum(model, _belief(belief), seed=seed,
                                       popsize=popsize, maxiter=maxiter)
    return i, seed, float(cost), np.asarray(controls).tolist()


def build_corpus(per_config: int = STATES_PER_RUN, processes: int | None = None,
                 log: Log | None = stderr_log, popsize: int = REF_POPSIZE,
                 maxiter: int = REF_MAXITER, seeds: Sequence[int] = REF_SEEDS,
                 keep: dict | None = None) -> dict:
    """The corpus document: states from ``collect_states`` with their reference optima.

    The reference searches (one per state and seed) run in a ``multiprocessing.Pool`` of
    ``processes`` workers (all cores by default); the best of the seeds is kept. Slow: minutes.
    ``keep``: a corpus document whose states (with their references) are kept for every
    configuration of the grid it has, so only the configurations it lacks are run and
    searched (``--extend-corpus``: a new mode's states added to a stored corpus).
    """
    import multiprocessing

    t0 = time.perf_counter()
    labels = [lab for lab, _ in corpus_configs()]
    kept = [st for st in (keep or {}).get("states", []) if st["config_label"] in labels]
    have = {st["config_label"] for st in kept}
    todo = [lab for lab in labels if lab not in have]
    states = collect_states(per_config, todo)
    if log:
        log(f"corpus: {len(states)} new states from {len(todo)} runs "
            f"({time.perf_counter() - t0:.1f} s), {len(kept)} kept; reference searches next")
    tasks = [(i, s, st["config"], {k: st.get(k) for k in BELIEF_KEYS}, popsize, maxiter)
             for i, st in enumerate(states) for s in seeds]
    # largest first (two targets cost about twice as much) for an even finish across workers
    tasks.sort(key=lambda t: -len(t[3]["track_means"]))
    found: dict[int, dict[int, tuple[float, list]]] = {i: {} for i in range(len(states))}
    processes = processes or os.cpu_count() or 1
    progress = Progress(len(tasks), prefix="reference", unit="task") if log else None
    with multiprocessing.Pool(processes) as pool:
        for i, seed, cost, controls in pool.imap_unordered(_reference_task, tasks, chunksize=1):
            found[i][seed] = (cost, controls)
            if progress:
                progress.update(1)
    if progress:
        progress.close()
    for i, st in enumerate(states):
        by_seed = found[i]
        best = min(seeds, key=lambda s: by_seed[s][0])
        st["reference"] = {"cost": by_seed[best][0], "controls": by_seed[best][1],
                           "seed": best, "costs_by_seed": [by_seed[s][0] for s in seeds]}
    order = {lab: i for i, lab in enumerate(labels)}
    states = sorted(kept + states, key=lambda st: (order[st["config_label"]], st["plan_index"]))
    meta = {
        "version": CORPUS_VERSION,
        "built_by": "guidance bench planner --rebuild-corpus",
        "runs": {"duration_s": DURATION_S, "modes": list(MODES), "n_targets": list(N_TARGETS),
                 "altitudes_m": list(ALTITUDES_M), "lambda1": LAMBDA1,
                 "lambda2s": {m: list(v) for m, v in LAMBDA2S.items()},
                 "seed": "zlib.crc32(config label) % 1000000, one run per configuration",
                 "states_per_run": per_config,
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


def read_corpus(path: str | Path = CORPUS_PATH) -> dict:
    """The stored corpus document as it is (meta and states)."""
    return _read(path)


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
            belief=_belief(st),
            warm_start=None if warm is None else np.array(warm),
            ref_cost=float(st["reference"]["cost"]),
            ref_controls=np.array(st["reference"]["controls"]),
            in_view=bool(st["in_view"])))
    return out
