"""``guidance sitl``: the sim vehicle and the daemon over loopback, one mission, one report.

    guidance sitl [--config FILE] [--seed N] [--speedup X] [--duration S] [--report DIR]
                  [--json]                        (--scenario FILE: the older name of --config)
    python -m guidance.sitl ... [--out URL ...]     (also: the sim's telemetry to a GCS)

Defaults: the product's (lookahead, burn ratio 1:400, one target at 500 m, 400 s), speedup 10
(``default_config``). Both
run as child processes of this one (``sys.executable -m sim_vehicle.cli`` and
``-m guidance.daemon_cli``) on a free loopback UDP port, the daemon listening as in the SPEC and the
sim sending to it; the sim starts its clock when it hears the daemon, flies ``duration`` seconds
of vehicle time and exits; then the daemon is stopped (SIGTERM) and both records are read.

The report directory gets: ``summary.json`` (the SPEC's keys and more), ``trajectory.png``
(UAV path, true and estimated target paths, the footprint of each frame with a detection),
``daemon.tlog`` (every message the daemon received and sent; ``mavlogdump.py`` reads it),
the two records (``sim.json``: truth; ``daemon.json``: plans, estimates, counters), both logs,
the configuration and the cue the daemon was given. Waits are bounded: a run that does not
finish within its wall-clock backstop is killed and raises ``SitlTimeout``.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

import bridge
from bridge.link import free_udp_port
from guidance import argtypes, mapview
from guidance.argtypes import EXIT_BAD_INPUT, UsageError, json_safe
from guidance.children import child_env as _env
from guidance.children import python_cmd, stop_process
from guidance.config import Config, ConfigError, config_from_dict, load_config, with_overrides
from guidance.experiment.progress import Progress
from guidance.flight_metrics import flight_metrics, fmt, tracking_metrics
from guidance.models.fuel import FuelTable
from guidance.sitl_autopilot import (
    DEFAULT_AUTOPILOT_SPEEDUP,
    VEHICLES,
    AutopilotRunFailed,
    check_path,
    fly_autopilot,
)
from guidance.sitl_calibrate import CALIBRATING
from guidance.sitl_calibrate import calibrate as calibrate_on
from guidance.sitl_vehicles import SitlBinaryMissing, SitlVehicleError
from sim_vehicle.vehicle import SimWorld

# a lookahead plan takes about 13 ms here: 0.13 s of vehicle time at 10x, 0.26 s at 20x, where
# the bundled vehicle beside the autopilots saw 58 % of its plans past the 0.5 s deadline
DEFAULT_SPEEDUP = 10.0
DEFAULT_REPORT_DIR = "sitl_report"
# wall seconds for two interpreters to start and find each other: a fresh checkout's first run
# compiles the numeric kernels (6 s idle, over 60 s on a loaded 2-core machine; cached after)
STARTUP_ALLOWANCE_S = 300.0
PROGRESS_EVERY_S = 10.0           # vehicle seconds between the sim's progress lines here


class SitlTimeout(TimeoutError):
    """A SITL run that did not finish within its wall-clock backstop."""


class SitlFailed(RuntimeError):
    """A child process failed; the message has the tail of its log."""


def default_config() -> Config:
    """The product's default: lookahead at ratio 1:400, one target at 500 m, 400 s."""
    return config_from_dict({})


@dataclass
class Children:
    sim: subprocess.Popen
    daemon: subprocess.Popen
    port: int


def start(cfg: Config, seed: int, speedup: float, report: Path, *, sim_args=(),
          daemon_args=(), port: int | None = None, sim_port: int | None = None) -> Children:
    """Write the configuration and the cue into ``report``, start the daemon, then the sim
    (sending to the daemon's ``port``, or to ``sim_port``: a relay in between, say)."""
    report.mkdir(parents=True, exist_ok=True)
    cfg_path, cue_path = report / "config.yaml", report / "cue.yaml"
    cfg_path.write_text(yaml.safe_dump(cfg.to_dict(), sort_keys=False))
    SimWorld(cfg, seed).prior().save(cue_path)
    port = port or free_udp_port()
    env = _env()
    daemon = subprocess.Popen(
        python_cmd("guidance.daemon_cli", "--mavlink", f"udpin:127.0.0.1:{port}", "--config",
                   cfg_path, "--cue", cue_path, "--tlog", report / "daemon.tlog",
                   "--record", report / "daemon.json", *daemon_args),
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=open(report / "daemon.log", "wb"), env=env)
    sim = subprocess.Popen(
        python_cmd("sim_vehicle.cli", "--mavlink", f"udpout:127.0.0.1:{sim_port or port}",
                   "--config",
                   cfg_path, "--seed", seed, "--speedup", speedup, "--duration",
                   cfg.scenario.duration_s, "--start", "controller", "--start-timeout",
                   STARTUP_ALLOWANCE_S, "--progress-every", PROGRESS_EVERY_S,
                   "--record", report / "sim.json", *sim_args),
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=open(report / "sim.log", "wb"), env=env)
    return Children(sim, daemon, port)


def _tail(path: Path, n: int = 5) -> str:
    try:
        return " | ".join(path.read_text(errors="replace").strip().splitlines()[-n:])
    except OSError:
        return "(no log)"


# the sim's progress line: "t=50 s: energy 1.57 Wh, observed 64 %, track error 3.1 m, guided"
PROGRESS_LINE = re.compile(r"t=(\d+) s: energy [\d.]+ Wh, observed ([\d, ]+) %"
                           r"(?:, track error ([\d.]+) m)?")


class MissionProgress:
    """The sim's log as a bar in vehicle seconds, with the live track error (the daemon's
    published primary track against the truth, as the sim sees it) and the observed share;
    its other lines above the bar."""

    def __init__(self, duration_s: float, stream=None):
        self.bar = Progress(int(round(duration_s)), stream=stream, prefix="mission",
                            unit="vehicle second")

    def __call__(self, line: str) -> None:
        m = PROGRESS_LINE.search(line)
        if m is None:
            self.bar.note(line)
            return
        info = f"observed {m[2].strip()} %" + (f", error {m[3]} m" if m[3] else "")
        self.bar.update(max(min(int(m[1]), self.bar.total) - self.bar.done, 0), info)

    def close(self) -> None:
        self.bar.close()


def fly(cfg: Config, seed: int, speedup: float, report: Path, *, progress=None, sim_args=(),
        daemon_args=(), backstop_s: float | None = None, port: int | None = None,
        sim_port: int | None = None, on_start=None) -> dict:
    """One mission: start both, wait for the sim to finish, stop the daemon, summarise.
    ``port`` / ``sim_port`` as ``start``'s; ``on_start(children)`` is called once both run."""
    duration = cfg.scenario.duration_s
    backstop_s = backstop_s or 3.0 * duration / speedup + STARTUP_ALLOWANCE_S
    t0 = time.monotonic()
    kids = start(cfg, seed, speedup, report, sim_args=sim_args, daemon_args=daemon_args,
                 port=port, sim_port=sim_port)
    try:
        if on_start is not None:
            on_start(kids)
        _wait(kids, report, t0 + backstop_s, progress)
    finally:
        stop_process(kids.sim)
        daemon_code = stop_process(kids.daemon)
    if kids.sim.returncode != 0:
        raise SitlFailed(f"sim-vehicle exited with {kids.sim.returncode}: "
                         f"{_tail(report / 'sim.log')}")
    if daemon_code not in (0, -signal.SIGTERM):
        raise SitlFailed(f"the daemon exited with {daemon_code}: {_tail(report / 'daemon.log')}")
    summary = summarise(json.loads((report / "sim.json").read_text()),
                        json.loads((report / "daemon.json").read_text()), speedup,
                        cfg.scenario.altitude_m, fuel=FuelTable.of(cfg.fuel.table))
    summary["wall_s"] = time.monotonic() - t0
    summary["report"] = str(report)
    (report / "summary.json").write_text(json.dumps(json_safe(summary), indent=1))
    return summary


def _wait(kids: Children, report: Path, backstop: float, progress) -> None:
    seen = 0
    while kids.sim.poll() is None:
        if kids.daemon.poll() is not None:
            raise SitlFailed(f"the daemon exited early with {kids.daemon.returncode}: "
                             f"{_tail(report / 'daemon.log')}")
        if time.monotonic() > backstop:
            kids.sim.kill()
            kids.daemon.kill()
            raise SitlTimeout(f"the mission did not finish within its {backstop:.0f} s "
                              f"wall-clock backstop; logs in {report}")
        if progress is not None:
            lines = (report / "sim.log").read_text(errors="replace").splitlines()
            for line in lines[seen:]:
                progress(line)
            seen = len(lines)
        time.sleep(0.2)


def summarise(sim: dict, daemon: dict, speedup: float, mission_altitude_m: float | None = None,
              vehicle: str = "sim", fuel: FuelTable | None = None) -> dict:
    """The SPEC's summary keys (and more) from the sim's truth and the daemon's record; the
    flight keys (``guidance.flight_metrics``, ``energy_table_wh`` from ``fuel``: the
    configuration's table, Table I by default) from the daemon's flight samples."""
    s, d = sim["summary"], daemon["summary"]
    link = d["link"]
    fl = flight_metrics(daemon.get("flight", []), mission_altitude_m
                        if mission_altitude_m is not None else float("nan"), fuel=fuel)
    flown = {k: fl[k] for k in ("crashed", "altitude_dev_m_max", "airspeed_m_s_min",
                                "airspeed_m_s_max", "roll_deg_max", "roll_err_deg_median",
                                "roll_err_deg_p90", "energy_table_wh", "handover_t_s")}
    return {
        "vehicle": vehicle, **flown, **tracking_metrics(sim, daemon),
        "duration_s": s["t_s"], "speedup": speedup, "energy_wh": s["energy_wh"],
        "commands_sent": d["commands_sent"], "plans": d["plans"],
        "plan_ms_median": d["plan_ms_median"], "deadline_misses": d["deadline_misses"],
        # beyond the SPEC's keys
        "seed": s["seed"],
        "plan_ms_max": d["plan_ms_max"], "plan_latency_s_median": d["plan_latency_s_median"],
        "plan_latency_s_max": d["plan_latency_s_max"], "plan_deadline_s": d["plan_deadline_s"],
        "energy_reported_wh": d["energy_reported_wh"],
        "frames_tracked": d["frames"], "loiter_entries": s["loiter_entries"],
        "sim_stalls": s["stalls"], "skipped_plans": d["skipped_plans"],
        "speedup_achieved": (s["t_s"] / s["flying_wall_s"]) if s.get("flying_wall_s") else None,
        "stale_events": d["stale_events"], "tracker_restarts": d["tracker_restarts"],
        "rejected_fields": d["rejected_fields"],
        "link_bad": {k: link[k] for k in ("bad_data", "truncated", "bad_signature",
                                          "unknown_id", "foreign_system", "not_for_us")},
    }


def plot(report: Path, truth: str = "sim.json") -> Path:
    """trajectory.png: map view (east right, north up) of the UAV, the targets and the looks."""
    sim = json.loads((report / truth).read_text())
    daemon = json.loads((report / "daemon.json").read_text())
    path = np.array(sim["path"])                           # (n, 3) t, north, east
    truth = np.array([st["targets"] for st in sim["steps"]])   # (n_steps, n_t, 4)
    est = [s["means"] for s in daemon["samples"]]
    looks = [(np.array(f["footprint_ne_m"]), any(f["detected"])) for f in sim["frames"]]
    s = sim["summary"]
    energy = f", {s['energy_wh']:.2f} Wh" if s.get("energy_wh") is not None else ""
    title = (f"SITL seed {s['seed']}: {s['t_s']:.0f} s{energy}, observed "
             + ", ".join(f"{p:.0f}" for p in s["observed_pct"]) + " %")
    lost, rois = _operator_marks(daemon, path)
    return mapview.draw(report / "trajectory.png", path[:, 1:3], truth[:, :, :2], looks, title,
                        np.array(est)[:, :, :2] if est else None, lost, rois)


def _operator_marks(daemon: dict, path: np.ndarray) -> tuple[list, list]:
    """The UAV's path (t, north, east rows, boot time) while a track was lost, and the ROI
    cues, from the daemon's events (its timeline: boot time is ``t_s - boot_s``)."""
    samples = daemon["samples"]
    zero = samples[0]["t_s"] - samples[0]["boot_s"] if samples else 0.0
    lost, spans, rois = set(), [], []
    for e in daemon["events"]:
        t = (e["t_s"] or 0.0) - zero
        if "roi_ne_m" in e:
            rois.append(tuple(e["roi_ne_m"]))
        if e.get("change") not in ("lost", "reacquired"):
            continue
        was = bool(lost)
        (lost.add if e["change"] == "lost" else lost.discard)(e["track"])
        if lost and not was:
            spans.append([t, math.inf])
        elif was and not lost:
            spans[-1][1] = t
    segs = [path[(path[:, 0] >= a) & (path[:, 0] <= b), 1:3] for a, b in spans]
    return [s for s in segs if len(s)], rois


# ---- the command ----------------------------------------------------------------------------
def add_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """``guidance sitl``'s options, for its own parser and ``guidance``'s subcommand."""
    p.add_argument("--config", "--scenario", dest="config", metavar="FILE",
                   help="configuration YAML (default: the built-in defaults, lookahead at 1:400, "
                        "one target at 500 m, 400 s); "
                        "--scenario is its older name")
    p.add_argument("--seed", type=argtypes.seed, default=0, metavar="N",
                   help="scenario seed (default 0)")
    p.add_argument("--speedup", type=argtypes.speedup, metavar="X",
                   help=f"vehicle time runs X times wall time (default {DEFAULT_SPEEDUP:g} for "
                        f"the bundled vehicle, 10 for a SITL autopilot)")
    p.add_argument("--duration", type=argtypes.duration_s, metavar="S",
                   help="vehicle seconds (default: the scenario's duration_s)")
    p.add_argument("--report", default=DEFAULT_REPORT_DIR, type=argtypes.output_dir,
                   metavar="DIR",
                   help=f"report directory (default ./{DEFAULT_REPORT_DIR})")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object "
                                                       "on the last line")
    p.add_argument("--out", action="append", default=[], type=argtypes.mavlink_url,
                   metavar="URL",
                   help="also send the sim's telemetry here, to watch in a ground station "
                        "(e.g. udpout:127.0.0.1:14551); repeatable")
    p.add_argument("--vehicle", choices=VEHICLES, default="sim",
                   help="sim: the bundled simulated vehicle (default); arduplane / px4: that "
                        "autopilot's own SITL (with --ardupilot / --px4), a camera process "
                        "and the daemon, as on a real aircraft")
    p.add_argument("--ardupilot", metavar="PATH", help="the ArduPlane SITL binary "
                   "(arduplane; its plane.parm beside it), for --vehicle arduplane")
    p.add_argument("--px4", metavar="PATH", help="the PX4 SITL directory (bin/px4 and etc/), "
                   "for --vehicle px4")
    p.add_argument("--instance", type=argtypes.instance, default=0, metavar="N",
                   help="the autopilot's instance number 0..9: its ports and scratch "
                        "directory (default 0), so several can run side by side")
    p.add_argument("--calibrate", action="store_true",
                   help="fly a calibration sweep of the configuration's airspeeds and banks "
                        "instead of a mission (sim or arduplane), fit its power table into "
                        "REPORT/power.yaml (for fuel.table_file) and print it")
    return p


def build_parser() -> argparse.ArgumentParser:
    return add_arguments(argtypes.OneLineParser(
        prog="guidance sitl",
        description="Fly one mission with the bundled sim "
                    "vehicle and the guidance daemon over loopback MAVLink, and write a report."))


def resolve(config: str | None, duration_s: float | None) -> Config:
    cfg = load_config(config) if config else default_config()
    if duration_s is not None:
        cfg = with_overrides(cfg, {"scenario.duration_s": float(duration_s)})
    return cfg


def run(config: str | None, seed: int, speedup: float | None, duration_s: float | None,
        report: str, as_json: bool, outs: tuple = (), vehicle: str = "sim",
        autopilot_path: str | None = None, instance: int = 0, calibrate: bool = False) -> int:
    """``guidance sitl`` with parsed arguments (also called by ``guidance.cli``)."""
    if calibrate and vehicle not in CALIBRATING:
        print(f"guidance sitl: --calibrate flies on {' or '.join(CALIBRATING)} (guidance "
              f"calibrate speaks the ArduPilot profile), not {vehicle}", file=sys.stderr)
        return EXIT_BAD_INPUT
    if vehicle != "sim" and not autopilot_path:
        flag = "--ardupilot" if vehicle == "arduplane" else "--px4"
        print(f"guidance sitl: --vehicle {vehicle} needs {flag} PATH (the autopilot's SITL "
              f"build; see the README's 'Real autopilots')", file=sys.stderr)
        return EXIT_BAD_INPUT
    if vehicle != "sim" and outs:
        print("guidance sitl: --out is for the bundled vehicle; with a SITL autopilot point the "
              "ground station at the autopilot's own ports", file=sys.stderr)
        return EXIT_BAD_INPUT
    speedup = speedup or (DEFAULT_SPEEDUP if vehicle == "sim" else DEFAULT_AUTOPILOT_SPEEDUP)
    if vehicle != "sim":
        try:
            check_path(vehicle, autopilot_path, Path(report) / "autopilot")
        except SitlBinaryMissing as e:
            print(f"guidance sitl: {e}", file=sys.stderr)
            return EXIT_BAD_INPUT
    try:
        cfg = resolve(config, duration_s)
    except ConfigError as e:
        print(f"guidance sitl: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    out = Path(report)
    sc = cfg.scenario
    if calibrate:
        return _calibrate(cfg, vehicle, autopilot_path, out, speedup, instance,
                          lambda line: print(f"  {line}", file=sys.stderr), as_json)
    print(f"sitl: {sc.n_targets} target(s) at {sc.altitude_m:g} m, ratio "
          f"{cfg.planner.lambda1:g}:{cfg.planner.lambda2:g}, {sc.duration_s:g} s at "
          f"{speedup:g}x, seed {seed}; report in {out}", file=sys.stderr)
    progress = MissionProgress(cfg.scenario.duration_s)
    try:
        if vehicle == "sim":
            summary = fly(cfg, seed, speedup, out, progress=progress,
                          sim_args=[a for o in outs for a in ("--out", o)])
        else:
            summary = fly_autopilot(cfg, seed, vehicle, autopilot_path, out, speedup=speedup,
                                    instance=instance, progress=progress)
    except SitlBinaryMissing as e:
        print(f"guidance sitl: {e}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (SitlTimeout, SitlFailed, AutopilotRunFailed, SitlVehicleError) as e:
        print(f"guidance sitl: {e}", file=sys.stderr)
        return 1
    finally:
        progress.close()
    try:
        png = plot(out, "sim.json" if vehicle == "sim" else "camera.json")
    except ImportError:
        png = None
        print("guidance sitl: matplotlib is not installed (pip install 'fovtrack[plots]'): no "
              "trajectory plot", file=sys.stderr)
    obs = ", ".join(f"{p:.0f}" for p in summary["observed_pct"])
    print(f"sitl: seed {seed}, {summary['duration_s']:.0f} s at {speedup:g}x in "
          f"{summary['wall_s']:.1f} s wall")
    if vehicle != "sim":
        print(f"  flight          {'CRASHED' if summary['crashed'] else 'no crash'}, altitude "
              f"within {fmt(summary['altitude_dev_m_max'])} m, airspeed "
              f"{fmt(summary['airspeed_m_s_min'])}-{fmt(summary['airspeed_m_s_max'])} m/s, roll "
              f"error {fmt(summary['roll_err_deg_median'])} deg median")
    print(f"  energy          {fmt(summary['energy_wh'], '.2f')} Wh (Table I over the flight: "
          f"{fmt(summary['energy_table_wh'], '.2f')} Wh)")
    print(f"  location error  {summary['error_m_mean']:.1f} m mean")
    print(f"  observed        {obs} % of frames (per target)")
    print(f"  plans           {summary['plans']}, {fmt(summary['plan_ms_median'], '.2f')} ms "
          f"median, {summary['deadline_misses']} late")
    print(f"  commands sent   {summary['commands_sent']}")
    print(f"  report          {out / 'summary.json'}"
          + (f", {png}" if png else "") + f", {out / 'daemon.tlog'}")
    if as_json:
        keys = ("duration_s", "speedup", "energy_wh", "error_m_mean", "observed_pct",
                "commands_sent", "plans", "plan_ms_median", "deadline_misses")
        print(json.dumps(json_safe({k: summary[k] for k in keys} | summary), allow_nan=False),
              flush=True)
    return 0


def _calibrate(cfg: Config, vehicle: str, path: str | None, out: Path, speedup: float,
               instance: int, progress, as_json: bool) -> int:
    """``guidance sitl --calibrate`` (``guidance.sitl_calibrate``)."""
    print(f"sitl: calibration flight on {vehicle} at {cfg.scenario.altitude_m:g} m, "
          f"{speedup:g}x; report in {out}", file=sys.stderr)
    try:
        doc = calibrate_on(cfg, vehicle, path, out, speedup=speedup, instance=instance,
                           progress=progress)
    except (AutopilotRunFailed, SitlVehicleError) as e:
        print(f"guidance sitl: {e}", file=sys.stderr)
        return 1
    except UsageError as e:                    # the fit refused: the coverage is printed
        print(e, file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"  report          {out / 'calibration.json'}, {doc['tlog']}")
    if as_json:
        print(json.dumps(json_safe(doc), allow_nan=False), flush=True)
    return 0


def run_args(args) -> int:
    """``guidance sitl`` from parsed options (``add_arguments``)."""
    path = args.ardupilot if args.vehicle == "arduplane" else args.px4
    return run(args.config, args.seed, args.speedup, args.duration, args.report, args.json,
               tuple(args.out), args.vehicle, path, args.instance, args.calibrate)


def main(argv: list[str] | None = None) -> int:
    bridge.enable_mavlink2()
    a = argtypes.parse_args(build_parser(), argv)
    if a is None:
        return EXIT_BAD_INPUT
    try:
        return run_args(a)
    except KeyboardInterrupt:
        print("guidance sitl: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
