"""The ``guidance`` command line (SPEC, "Commands a user runs").

Commands: the bare daemon form ``guidance --mavlink URL`` (``guidance.daemon``),
``guidance sitl`` (``guidance.sitl``), ``guidance mission`` (one in-process run, no MAVLink),
``guidance bench planner``, ``guidance experiment`` / ``guidance report`` (in
``guidance.experiment.cli``), ``guidance fit-power`` (``guidance.power_cli``) and
``guidance calibrate`` (``guidance.calibrate``).

Conventions: bad input (an unknown or ill-typed configuration key, a malformed ``--set``, a
negative seed) is one line on standard error naming what was wrong and what is allowed, exit
code 2, no traceback. With ``--json`` the last line of standard output is one JSON object;
progress of long work goes to standard error.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from guidance import argtypes, autopilot_table, calibrate, power_cli, sitl
from guidance.argtypes import EXIT_BAD_INPUT, OneLineParser, UsageError, json_safe
from guidance.config import (
    Config,
    ConfigError,
    config_key,
    load_config,
)

# The commands' own modules (mission, bench, daemon_cli, experiment.cli, mapview) and matplotlib
# are imported inside the command that needs them, for the others' start-up; none of these
# imports breaks a cycle (tests/test_import_direction.py checks them with the rest).


def _parse_value(text: str) -> Any:
    """A ``--set`` value: YAML scalar (``200``, ``robust``, ``true``), numbers like ``1e3`` too."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    if isinstance(value, str):
        for conv in (int, float):
            try:
                return conv(value)
            except ValueError:
                pass
    return value


def parse_overrides(items: list[str]) -> dict[str, Any]:
    """``["scenario.altitude_m=200", ...]`` -> ``{"scenario.altitude_m": 200}``, keys checked
    (``guidance.config.config_key``)."""
    out = {}
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ConfigError(f"--set: expected KEY=VALUE (e.g. scenario.altitude_m=200), "
                              f"got {item!r}")
        try:
            config_key(key)
        except ConfigError as exc:
            raise ConfigError(f"--set {exc}") from None
        out[key] = _parse_value(text)
    return out


def resolve_config(path: str | None, sets: list[str]) -> Config:
    """The configuration of a run: defaults, then ``--config FILE``, then ``--set`` items."""
    overrides = parse_overrides(sets or [])
    return load_config(path, overrides)


# --------------------------------------------------------------------------- the parser

def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="guidance",
                description="UAV moving-target tracking guidance (POMDP / NBO). With no "
                            "subcommand and --mavlink, the guidance daemon (guidance --mavlink "
                            "URL --help for its options).")
    p.add_argument("--mavlink", metavar="URL",
                   help="run the guidance daemon on this pymavlink connection string")
    p.add_argument("--config", dest="daemon_config", metavar="FILE",
                   help="daemon configuration (YAML)")
    p.add_argument("--tlog", metavar="FILE", help="daemon telemetry log")
    p.add_argument("--signing-key", metavar="FILE", help="MAVLink 2 signing key")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)

    m = sub.add_parser("mission", help="fly one in-process mission (no MAVLink) and print "
                                       "its metrics")
    m.add_argument("--config", metavar="FILE", help="configuration (YAML, see "
                                                    "configs/default.yaml)")
    m.add_argument("--seed", type=argtypes.seed, default=0, metavar="N",
                   help="scenario seed, integer >= 0 (default 0)")
    m.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override one configuration key, e.g. scenario.altitude_m=200 "
                        "(repeatable)")
    m.add_argument("--plot", metavar="FILE", help="write a map of the run (PNG): the UAV's "
                   "path, true and estimated targets, footprints that saw one (needs the "
                   "plots extra)")
    m.add_argument("--json", action="store_true",
                   help="print the metrics as one JSON object on the last line")

    b = sub.add_parser("bench", help="benchmarks")
    bsub = b.add_subparsers(dest="bench", metavar="WHAT", parser_class=OneLineParser)
    bsub.required = True
    bp = bsub.add_parser("planner", help="our planner against the SLSQP baseline and a "
                                         "reference optimum, on a stored corpus of beliefs")
    bp.add_argument("--json", action="store_true",
                    help="print the summary as one JSON object on the last line")
    bp.add_argument("--rebuild-corpus", action="store_true",
                    help="regenerate the corpus and its reference optima first (slow: all "
                         "cores, several minutes)")
    bp.add_argument("--extend-corpus", action="store_true",
                    help="add the states of the configurations the corpus lacks (a new "
                         "mode's), with their reference optima; the stored ones are kept")
    bp.add_argument("--corpus", metavar="FILE", help="corpus file (default: the packaged "
                                                     "guidance/data/bench_corpus.json)")
    bp.add_argument("--repeats", type=argtypes.repeat_count, default=5, metavar="N",
                    help="timed plans per state and planner (default 5, median kept)")
    bp.add_argument("--processes", type=argtypes.worker_count, metavar="N",
                    help="workers of the corpus rebuild (default: all cores)")

    autopilot_table.add_arguments(bsub.add_parser(
        "autopilots", help="the daemon on ArduPlane and PX4 SITL against the bundled vehicle, "
                           "seed for seed: one table (slow: about 4 min per seed and case)"))

    sitl.add_arguments(sub.add_parser("sitl", help="sim vehicle + daemon over loopback, one "
                                                    "mission and its report"))

    calibrate.add_arguments(sub.add_parser(
        "calibrate", help="fly a sweep of airspeed and bank (ArduPlane GUIDED, or the bundled "
                          "sim-vehicle) and log it for fit-power"))
    power_cli.add_arguments(sub.add_parser(
        "fit-power", help="fit the aircraft's own power table (Table I's form) to its flight "
                          "logs, for fuel.table_file"))

    e = sub.add_parser("experiment", help="Monte Carlo sweep (see configs/paper.yaml)")
    e.add_argument("file", metavar="FILE")
    e.add_argument("--runs", type=argtypes.run_count, metavar="N")
    e.add_argument("--workers", type=argtypes.worker_count, metavar="N")
    e.add_argument("--scheduler", metavar="ADDRESS")
    e.add_argument("--db", type=argtypes.output_file, metavar="FILE")
    e.add_argument("--report", type=argtypes.output_dir, metavar="DIR")
    e.add_argument("--json", action="store_true")

    r = sub.add_parser("report", help="re-render an experiment's tables and figures")
    r.add_argument("db", metavar="DB")
    r.add_argument("dir", type=argtypes.output_dir, metavar="DIR")
    r.add_argument("--sweep", metavar="FILE",
                   help="only this sweep file's configurations, seeds below its runs (a "
                        "database that holds several sweeps)")
    return p


# --------------------------------------------------------------------------- commands

def _print_json(obj: dict) -> None:
    print(json.dumps(json_safe(obj), allow_nan=False), flush=True)


def cmd_mission(args) -> int:
    from guidance.mission import run_mission

    cfg = resolve_config(args.config, args.set)
    if args.plot:
        _check_plot_target(args.plot)
    t0 = time.perf_counter()
    res = run_mission(cfg, args.seed, record=bool(args.plot))
    wall_s = time.perf_counter() - t0
    sc, pl = cfg.scenario, cfg.planner
    out = {
        **res.metrics(),
        "mode": cfg.mode, "n_targets": sc.n_targets, "altitude_m": sc.altitude_m,
        "lambda1": pl.lambda1, "lambda2": pl.lambda2, "planner": pl.kind,
        "duration_s": sc.duration_s, "wall_s": wall_s,
    }
    per_t = ", ".join(f"{e:.1f}" for e in res.error_m_per_target)
    obs = ", ".join(f"{o:.0f}" for o in res.observed_pct)
    print(f"mission: mode {cfg.mode}, planner {pl.kind}, {sc.n_targets} target(s), altitude "
          f"{sc.altitude_m:g} m, burn ratio {pl.lambda1:g}:{pl.lambda2:g}, "
          f"{sc.duration_s:g} s, seed {args.seed}")
    print(f"  energy          {res.energy_wh:.2f} Wh")
    print(f"  location error  {res.error_m_mean:.1f} m mean (per target: {per_t})")
    print(f"  observed        {obs} % of frames (per target)")
    print(f"  all observed    {'yes' if res.all_observed else 'no'}; lost at the end: "
          f"{'yes' if res.lost_at_end else 'no'}")
    print(f"  plans           {res.plans}, {res.plan_ms_median:.2f} ms median, "
          f"{res.plan_ms_max:.2f} ms max")
    print(f"  wall time       {wall_s:.2f} s")
    if args.plot:
        print(f"  map             {_plot_mission(args.plot, res, cfg, args.seed)}")
    if args.json:
        _print_json(out)
    return 0


def _check_plot_target(path: str) -> None:
    """Refuse before flying: a missing matplotlib or a directory that is not there."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise UsageError("guidance mission: --plot needs matplotlib (pip install "
                         "'fovtrack[plots]')") from None
    parent = Path(path).expanduser().resolve().parent
    if not parent.is_dir():
        raise UsageError(f"guidance mission: --plot {path}: directory {parent.name!r} does "
                         f"not exist")


def _plot_mission(path: str, res, cfg, seed: int) -> str:
    from guidance import mapview

    h = res.history
    sc, pl = cfg.scenario, cfg.planner
    looks = [(fp, bool(np.any(d))) for fp, d in zip(h["footprint"], h["detected"], strict=True)]
    title = (f"mission seed {seed}: {cfg.mode} {pl.kind} {pl.lambda1:g}:{pl.lambda2:g}, "
             f"{sc.altitude_m:g} m, {res.energy_wh:.2f} Wh, observed "
             + ", ".join(f"{o:.0f}" for o in res.observed_pct) + " %")
    return str(mapview.draw(path, h["uav"][:, :2], h["targets"][:, :, :2], looks, title,
                            h["means"][:, :, :2]))


def cmd_bench_planner(args) -> int:
    from guidance import bench

    path = args.corpus or bench.CORPUS_PATH
    t0 = time.perf_counter()
    if args.rebuild_corpus or args.extend_corpus:
        keep = None
        if args.extend_corpus and not args.rebuild_corpus:
            try:
                keep = bench.read_corpus(path)
            except ValueError as exc:
                raise UsageError(f"guidance bench planner: {exc}") from None
        print(f"{'extending' if keep else 'rebuilding'} the bench corpus into {path} (several "
              "minutes)", file=sys.stderr)
        doc = bench.build_corpus(processes=args.processes, keep=keep)
        bench.save_corpus(doc, path)
        print(f"corpus {'extended' if keep else 'rebuilt'}: {len(doc['states'])} states in "
              f"{time.perf_counter() - t0:.0f} s", file=sys.stderr)
    try:
        states = bench.load_corpus(path)
        meta = bench.corpus_meta(path)
    except ValueError as exc:
        raise UsageError(f"guidance bench planner: {exc}") from None
    summary = bench.run_bench(states, repeats=args.repeats, baseline_repeats=args.repeats)
    summary["corpus"] = str(path)
    summary["reference"] = meta["reference"]
    summary["wall_s"] = time.perf_counter() - t0
    print(bench.format_table(summary, meta))
    if args.json:
        _print_json(summary)
    return 0


def _daemon_form(argv: list[str]) -> bool:
    """``--mavlink`` and no subcommand: the daemon, which parses its own options."""
    commands = {"mission", "bench", "sitl", "experiment", "report", "fit-power",
                "calibrate"}
    return any(a == "--mavlink" or a.startswith("--mavlink=") for a in argv) \
        and not commands & set(argv)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if _daemon_form(argv):
        from guidance import daemon_cli
        return daemon_cli.main(argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            if args.mavlink:
                from guidance import daemon_cli
                return daemon_cli.main(argv)
            raise UsageError("guidance: give a command (mission, bench, sitl, experiment, "
                             "report, fit-power, calibrate) or --mavlink URL (see --help)")
        if args.mavlink or args.daemon_config or args.tlog or args.signing_key:
            raise UsageError("guidance: --mavlink, --config, --tlog and --signing-key before "
                             "a command belong to the daemon form, which takes no command")
        if args.command == "mission":
            return cmd_mission(args)
        if args.command == "bench":
            if args.bench == "autopilots":
                return autopilot_table.cmd(args)
            return cmd_bench_planner(args)
        if args.command == "fit-power":
            return power_cli.cmd(args)
        if args.command == "calibrate":
            return calibrate.cmd(args)
        if args.command in ("experiment", "report"):
            from guidance.experiment import cli as experiment_cli
            cmd = experiment_cli.cmd_experiment if args.command == "experiment" else \
                experiment_cli.cmd_report
            return cmd(args)
        # the only command left: sitl
        return sitl.run_args(args)
    except UsageError as exc:
        print(str(exc), file=sys.stderr)
        return EXIT_BAD_INPUT
    except ConfigError as exc:                       # names the key and what is allowed
        print(f"guidance {args.command}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("guidance: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
