"""``guidance bench autopilots``: the daemon on ArduPlane and PX4 SITL against the bundled
vehicle, seed for seed, in three cases (one target at 500 m, one at 200 m, two at 500 m).

Every run is one ``guidance sitl`` mission (``guidance.sitl_autopilot.fly_autopilot``) and
its bundled-vehicle twin on the same seed and the same planning envelope
(``airframe_config``). Runs go one after the other: a SITL autopilot and the daemon fill two
cores, and a second one beside them would make both late. Each finished pair is appended to
``OUT/rows.jsonl`` at once, and a second call with the same ``OUT`` skips the pairs already
there, so an interrupted table loses at most the run in flight. ``OUT/table.md`` is the
summary: per case and autopilot, the mean over seeds of the tracking and energy figures and
the extremes of the flight envelope.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from guidance import argtypes
from guidance.argtypes import EXIT_BAD_INPUT, json_safe
from guidance.config import Config, with_overrides
from guidance.experiment.sweep import config_hash
from guidance.sitl import SitlFailed, SitlTimeout, default_config, fly
from guidance.sitl_autopilot import (
    AutopilotRunFailed,
    airframe_config,
    check_path,
    fly_autopilot,
)
from guidance.sitl_vehicles import SitlBinaryMissing, SitlVehicleError

CASES: dict[str, dict] = {
    "500m-1": {},
    "200m-1": {"scenario.altitude_m": 200.0},
    "500m-2": {"scenario.n_targets": 2},
}
# The speedups the autopilot tests use: ArduPlane is exact at 10x; PX4's lockstep starves its
# links past about 5x on two cores.
SPEEDUP = {"arduplane": 10.0, "px4": 5.0}
SIM_SPEEDUP = 20.0
# The SIH airplane flies 10-13 m/s: a 10 m/s target would outrun it (as in the tests).
VEHICLE_OVERRIDES = {"arduplane": {}, "px4": {"scenario.target_speed_m_s": 5.0}}

KEYS = ("error_m_mean", "observed_pct", "energy_wh", "energy_table_wh", "roll_err_deg_median",
        "roll_err_deg_p90", "roll_err_deg_p90_settled", "altitude_dev_m_max",
        "airspeed_m_s_min", "airspeed_m_s_max", "roll_deg_max", "deadline_misses", "plans",
        "crashed", "all_observed", "lost_at_end", "wall_s", "speedup_achieved")
SIM_KEYS = ("error_m_mean", "observed_pct", "energy_wh", "deadline_misses", "plans", "wall_s")


@dataclass(frozen=True)
class Job:
    case: str
    vehicle: str
    seed: int

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.case, self.vehicle, self.seed)


def mission(case: str, vehicle: str) -> Config:
    """The mission of ``case`` as ``vehicle`` flies it (the product's default: lookahead at
    1:400, 400 s)."""
    return with_overrides(default_config(), {**CASES[case], **VEHICLE_OVERRIDES[vehicle]})


def mission_hash(case: str, vehicle: str) -> str:
    """The identity of the configuration ``case`` flies on ``vehicle`` (``config_hash``):
    each row carries it, so a table is never continued with another mode, ratio or default."""
    return config_hash(mission(case, vehicle))


class TableMismatch(ValueError):
    """``OUT/rows.jsonl`` holds rows of another mission than this code's: a one-line refusal."""


def jobs(cases: Iterable[str], vehicles: Iterable[str], seeds: Iterable[int]) -> list[Job]:
    """Case by case, seed by seed, each seed on every autopilot: a cut-short table has whole
    cases and whole seeds."""
    return [Job(c, v, s) for c in cases for s in seeds for v in vehicles]


def load_rows(path: Path) -> list[dict]:
    """The rows already measured; a torn last line (a run killed while writing) is dropped."""
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        try:
            rows.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return rows


def run_job(job: Job, paths: dict[str, Path], out: Path, instance: int) -> dict:
    """One autopilot mission and its bundled-vehicle twin: one row. A run that fails (a
    process died, the handover never came) is a row too, with ``failed``: the reason, and
    the logs under ``out/runs``."""
    cfg = mission(job.case, job.vehicle)
    root = out / "runs" / f"{job.case}-{job.vehicle}-{job.seed}"
    head = {"case": job.case, "vehicle": job.vehicle, "seed": job.seed,
            "mission": mission_hash(job.case, job.vehicle)}
    try:
        ref = fly(airframe_config(cfg, job.vehicle), job.seed, SIM_SPEEDUP, root / "sim")
        s = fly_autopilot(cfg, job.seed, job.vehicle, paths[job.vehicle], root / job.vehicle,
                          speedup=SPEEDUP[job.vehicle], instance=instance)
    except SitlBinaryMissing:
        raise
    except (SitlTimeout, SitlFailed, AutopilotRunFailed, SitlVehicleError) as e:
        return {**head, "failed": str(e)}
    # the machine's load when the run ended: a run beside other work is not a clean figure
    return {**head, **{k: s[k] for k in KEYS}, "sim": {k: ref[k] for k in SIM_KEYS},
            "load_1min": os.getloadavg()[0]}


def measure(todo: list[Job], paths: dict[str, Path], out: Path, instance: int,
            progress: Callable[[str], None]) -> list[dict]:
    """Run the jobs not yet in ``out/rows.jsonl``, appending each row as it comes. Rows of
    another mission (``mission_hash``), or of a table older than the hash, are refused
    (``TableMismatch``) before anything flies."""
    rows_path = out / "rows.jsonl"
    rows = load_rows(rows_path)
    for r in rows:
        want = mission_hash(r["case"], r["vehicle"]) if r.get("case") in CASES and \
            r.get("vehicle") in SPEEDUP else None
        if r.get("mission") != want:
            why = ("does not name its mission (a table from before rows did)"
                   if "mission" not in r else f"was flown with mission {r['mission']}, "
                   f"not this code's {want}")
            raise TableMismatch(f"{rows_path}: the row of {r.get('case')} "
                                f"{r.get('vehicle')} seed {r.get('seed')} {why}; fly into a "
                                f"new --out directory")
    out.mkdir(parents=True, exist_ok=True)
    whole = "".join(json.dumps(r) + "\n" for r in rows)
    if rows_path.exists() and rows_path.read_text() != whole:
        rows_path.write_text(whole)              # a torn last line off, before appending
    done = {(r["case"], r["vehicle"], r["seed"]) for r in rows}
    left = [j for j in todo if j.key not in done]
    progress(f"{len(todo) - len(left)} of {len(todo)} runs already in {rows_path}; "
             f"{len(left)} to fly")
    t0 = time.monotonic()
    for i, job in enumerate(left, 1):
        row = run_job(job, paths, out, instance)
        with rows_path.open("a") as f:
            f.write(json.dumps(json_safe(row)) + "\n")
        rows.append(row)
        eta = (time.monotonic() - t0) / i * (len(left) - i)
        what = f"FAILED: {row['failed']}" if "failed" in row else (
            f"error {row['error_m_mean']:.1f} m (bundled {row['sim']['error_m_mean']:.1f}), "
            f"observed {_mean_obs(row):.0f} % ({_mean_obs(row['sim']):.0f}), "
            f"{row['wall_s']:.0f} s wall")
        progress(f"[{i}/{len(left)}] {job.case} {job.vehicle} seed {job.seed}: {what}; "
                 f"about {eta / 60:.0f} min left")
    wanted = {j.key for j in todo}
    return [r for r in rows if (r["case"], r["vehicle"], r["seed"]) in wanted]


def _mean_obs(row: dict) -> float:
    return float(np.mean(row["observed_pct"]))


def _mean(values, of=np.mean) -> float | None:
    """``of`` (the mean, or max / min) of the values that are there; None if none is."""
    v = [x for x in values if x is not None]
    return float(of(v)) if v else None


# column: (the runs' key, how seeds combine, also of the bundled vehicle's runs as sim_<column>).
# ``sum`` adds counts; np.mean / max / min are taken over the values that are there.
COLUMNS = {"error_m": ("error_m_mean", np.mean, True), "energy_wh": ("energy_wh", np.mean, True),
           "energy_table_wh": ("energy_table_wh", np.mean, False),
           "roll_err_deg_median": ("roll_err_deg_median", np.mean, False),
           "roll_err_deg_p90": ("roll_err_deg_p90", np.mean, False),
           "roll_err_deg_p90_settled": ("roll_err_deg_p90_settled", np.mean, False),
           "altitude_dev_m_max": ("altitude_dev_m_max", max, False),
           "airspeed_m_s_min": ("airspeed_m_s_min", min, False),
           "airspeed_m_s_max": ("airspeed_m_s_max", max, False),
           "roll_deg_max": ("roll_deg_max", max, False),
           "late_plans": ("deadline_misses", sum, True), "plans": ("plans", sum, False),
           "wall_s": ("wall_s", np.mean, True),
           "speedup_achieved": ("speedup_achieved", np.mean, False)}


def aggregate(rows: list[dict]) -> list[dict]:
    """Per case and autopilot: means over seeds, envelope extremes, sums of late plans."""
    out = []
    for case in dict.fromkeys(r["case"] for r in rows):
        for vehicle in dict.fromkeys(r["vehicle"] for r in rows if r["case"] == case):
            mine = [r for r in rows if r["case"] == case and r["vehicle"] == vehicle]
            rs = [r for r in mine if "failed" not in r]
            if not rs:
                continue
            row = {"case": case, "vehicle": vehicle, "seeds": sorted(r["seed"] for r in rs),
                   "failed": sorted(r["seed"] for r in mine if "failed" in r),
                   "crashed": sum(bool(r["crashed"]) for r in rs),
                   "lost_at_end": sum(bool(r["lost_at_end"]) for r in rs),
                   "observed_pct": _mean(_mean_obs(r) for r in rs),
                   "sim_observed_pct": _mean(_mean_obs(r["sim"]) for r in rs),
                   "load_1min_max": max((r.get("load_1min") or 0.0) for r in rs)}
            for column, (key, of, with_sim) in COLUMNS.items():
                row[column] = _mean((r[key] for r in rs), of)
                if with_sim:
                    row[f"sim_{column}"] = _mean((r["sim"][key] for r in rs), of)
            out.append(row)
    return out


def _f(x, spec: str = ".1f") -> str:
    return "-" if x is None else format(x, spec)


def format_table(summary: list[dict]) -> str:
    """Markdown: one row per case and autopilot, the bundled vehicle's figure in brackets."""
    head = ("| case | autopilot | seeds | failed | crashed | error m (bundled) "
            "| observed % (bundled) | lost at end | energy Wh: battery / Table I (bundled) "
            "| roll err deg: median / p90 / p90 settled | alt dev m max | airspeed m/s "
            "| roll max deg | late plans (bundled) | wall s (bundled) | speedup | load max |")
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for a in summary:
        lines.append(
            f"| {a['case']} | {a['vehicle']} | {len(a['seeds'])} | {len(a['failed'])} "
            f"| {a['crashed']} "
            f"| {_f(a['error_m'])} ({_f(a['sim_error_m'])}) "
            f"| {_f(a['observed_pct'], '.0f')} ({_f(a['sim_observed_pct'], '.0f')}) "
            f"| {a['lost_at_end']} "
            f"| {_f(a['energy_wh'], '.2f')} / {_f(a['energy_table_wh'], '.2f')} "
            f"({_f(a['sim_energy_wh'], '.2f')}) "
            f"| {_f(a['roll_err_deg_median'])} / {_f(a['roll_err_deg_p90'])} / "
            f"{_f(a['roll_err_deg_p90_settled'])} "
            f"| {_f(a['altitude_dev_m_max'])} "
            f"| {_f(a['airspeed_m_s_min'])}-{_f(a['airspeed_m_s_max'])} "
            f"| {_f(a['roll_deg_max'])} "
            f"| {a['late_plans']}/{a['plans']} ({a['sim_late_plans']}) "
            f"| {_f(a['wall_s'], '.0f')} ({_f(a['sim_wall_s'], '.0f')}) "
            f"| {_f(a['speedup_achieved'])}x | {_f(a['load_1min_max'])} |")
    return "\n".join(lines)


def add_arguments(p) -> None:
    """``guidance bench autopilots``' options."""
    p.add_argument("--ardupilot", metavar="PATH", help="the ArduPlane SITL binary (plane.parm "
                   "beside it); needed when --vehicles has arduplane")
    p.add_argument("--px4", metavar="PATH", help="the PX4 SITL directory (bin/px4 and etc/); "
                   "needed when --vehicles has px4")
    p.add_argument("--vehicles", type=_choices(SPEEDUP), default=list(SPEEDUP),
                   metavar="A,B", help="autopilots, comma-separated (default arduplane,px4)")
    p.add_argument("--cases", type=_choices(CASES), default=list(CASES), metavar="A,B",
                   help="cases, comma-separated, of " + ", ".join(CASES) + " (default all: "
                        "one target at 500 m, one at 200 m, two at 500 m)")
    p.add_argument("--seeds", type=argtypes.seed_range, default=list(range(10)),
                   metavar="A-B", help="seeds, a range A-B or one N (default 0-9)")
    p.add_argument("--out", default="autopilot_table", type=argtypes.output_dir, metavar="DIR",
                   help="rows.jsonl, table.md and each run's report; a second call with the "
                        "same DIR flies only what is missing (default ./autopilot_table)")
    p.add_argument("--instance", type=argtypes.instance, default=0, metavar="N",
                   help="the autopilots' instance number 0..9 (default 0)")
    p.add_argument("--json", action="store_true",
                   help="print the summary as one JSON object on the last line")


def _choices(allowed):
    def parse(text: str) -> list[str]:
        items = [t.strip() for t in text.split(",") if t.strip()]
        bad = [t for t in items if t not in allowed]
        if bad or not items:
            raise argparse.ArgumentTypeError(
                f"{text!r}: give a comma-separated list of {', '.join(allowed)}")
        return list(dict.fromkeys(items))
    return parse


def cmd(args) -> int:
    """``guidance bench autopilots`` with parsed arguments."""
    paths = {"arduplane": args.ardupilot, "px4": args.px4}
    flag = {"arduplane": "--ardupilot", "px4": "--px4"}
    out = Path(args.out)
    for v in args.vehicles:
        if not paths[v]:
            print(f"guidance bench autopilots: {v} needs {flag[v]} PATH (the autopilot's SITL "
                  f"build; see the README's 'Real autopilots'), or leave it out of --vehicles",
                  file=sys.stderr)
            return EXIT_BAD_INPUT
        try:
            check_path(v, paths[v], out / "check")
        except SitlBinaryMissing as e:
            print(f"guidance bench autopilots: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    return run({v: Path(paths[v]) for v in args.vehicles}, out, args.cases, args.vehicles,
               args.seeds, args.instance, args.json)


def run(paths: dict[str, Path], out: Path, cases: list[str], vehicles: list[str],
        seeds: list[int], instance: int, as_json: bool) -> int:
    def progress(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    try:
        rows = measure(jobs(cases, vehicles, seeds), paths, out, instance, progress)
    except TableMismatch as e:
        print(f"guidance bench autopilots: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    summary = aggregate(rows)
    table = format_table(summary)
    (out / "table.md").write_text(
        "Each autopilot mission against the bundled vehicle on the same seed and planning "
        "envelope; means over seeds, extremes of the envelope, late plans summed.\n\n"
        + table + "\n")
    print(table)
    if as_json:
        print(json.dumps(json_safe({"cases": summary})))
    return 0
