"""``guidance experiment FILE ...`` and ``guidance report DB DIR``: the command-line shell.

``cmd_experiment(args)`` and ``cmd_report(args)`` take the argparse namespaces of
``guidance.cli`` (attributes ``file, runs, workers, scheduler, db, report, json`` and
``db, dir, sweep``) and return the exit code: 0 done, 1 some runs failed, 2 bad input (one line on
standard error naming it), 130 interrupted (every finished run kept; rerun to resume).
Also runnable alone: ``python -m guidance.experiment experiment FILE ...``.
"""

from __future__ import annotations

import argparse
import json
import sys

from guidance import argtypes
from guidance.argtypes import json_safe
from guidance.experiment.progress import Progress
from guidance.experiment.runner import make_executor, run_sweep
from guidance.experiment.stats import json_config_summary
from guidance.experiment.store import Store, command_line
from guidance.experiment.sweep import ExperimentError, load_sweep

DEFAULT_DB = "experiments.sqlite"
EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERRUPTED = 1, 2, 130


def experiment_summary(sweep, store: Store, runs: int, outcome) -> dict:
    """The ``--json`` object (SPEC keys first, then extras)."""
    configs = []
    for sc in sweep.configs:
        cfg = sc.cfg
        configs.append({
            "n_targets": cfg.scenario.n_targets, "altitude_m": cfg.scenario.altitude_m,
            "lambda1": cfg.planner.lambda1, "lambda2": cfg.planner.lambda2,
            **json_config_summary(store.rows(sc.hash, max_seed=runs)),
            "mode": cfg.mode, "planner": cfg.planner.kind, "config_hash": sc.hash,
        })
    return {
        "runs_done": outcome.runs_done, "runs_total": outcome.runs_total,
        "wall_s": outcome.wall_s, "runs_per_s": outcome.runs_per_s, "configs": configs,
        "runs_expected": outcome.runs_expected, "runs_failed": len(outcome.failures),
        "workers": outcome.workers, "executor": outcome.executor, "db": store.path,
        "interrupted": outcome.interrupted,
    }


def cmd_experiment(args) -> int:
    prog = "guidance experiment"
    try:
        sweep = load_sweep(args.file)
        runs = args.runs or sweep.runs
        if args.scheduler and args.workers:
            raise ExperimentError("--workers: the cluster's workers run the sweep when "
                                  "--scheduler is given; drop one of them")
        db = args.db or DEFAULT_DB
        Store.check(db)                         # refuse a foreign file before anything else
        executor = make_executor(args.workers, args.scheduler)
        try:
            store = Store.open(db)
        except ExperimentError:
            executor.close()
            raise
    except ExperimentError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        store.add_sweep(sweep, command_line(), executor.description)
        total = runs * len(sweep.configs)
        done0 = store.count([c.hash for c in sweep.configs], runs)
        print(f"{prog}: {sweep.name}: {len(sweep.configs)} configurations x {runs} runs = "
              f"{total} runs; {done0} already in {store.path}, {total - done0} to do on "
              f"{executor.description}", file=sys.stderr)
        progress = Progress(total - done0)
        outcome = run_sweep(sweep, store, runs, executor, progress)
        progress.close()
        per_worker = outcome.runs_per_s / max(1, outcome.workers)
        print(f"{prog}: {outcome.runs_done} runs in {outcome.wall_s:.1f} s "
              f"({outcome.runs_per_s:.2f} runs/s, {per_worker:.2f} per worker); "
              f"{outcome.runs_total}/{total} rows of this sweep in {store.path}",
              file=sys.stderr)
        code = 0
        if outcome.interrupted:
            print(f"{prog}: interrupted; every finished run is stored: rerun the same "
                  f"command to resume", file=sys.stderr)
            code = EXIT_INTERRUPTED
        elif outcome.fatal:
            print(f"{prog}: stopped: {outcome.fatal}; every finished run is stored: rerun "
                  f"the same command to resume", file=sys.stderr)
            code = EXIT_FAILED
        elif outcome.failures:
            label, seed, err = outcome.failures[0]
            print(f"{prog}: {len(outcome.failures)} runs failed and wrote no row (first: "
                  f"{label}, seed {seed}: {err}); rerun to retry them", file=sys.stderr)
            code = EXIT_FAILED
        summary = experiment_summary(sweep, store, runs, outcome)
        if args.report and not (outcome.interrupted or outcome.fatal):
            from guidance.experiment.report import render_report  # see cmd_report
            index = render_report(store, args.report)
            print(f"{prog}: report in {index}", file=sys.stderr)
            summary["report"] = str(index)
    finally:
        store.close()
    if args.json:
        print(json.dumps(json_safe(summary), allow_nan=False), flush=True)
    return code


def cmd_report(args) -> int:
    # here, not at the top: the report's tables load the numba models, which a sweep's driver
    # does not need; it breaks no cycle
    from guidance.experiment.report import render_report

    try:
        sweep = load_sweep(args.sweep) if args.sweep else None
        with Store.open(args.db, readonly=True) as store:
            index = render_report(store, args.dir, sweep=sweep)
    except ExperimentError as exc:
        print(f"guidance report: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    print(f"guidance report: {index}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The same arguments as ``guidance experiment`` / ``guidance report``."""
    p = argtypes.OneLineParser(prog="python -m guidance.experiment")
    sub = p.add_subparsers(dest="command", required=True, parser_class=argtypes.OneLineParser)
    e = sub.add_parser("experiment", help="run a Monte Carlo sweep")
    e.add_argument("file", metavar="FILE", help="sweep file (YAML, see configs/paper.yaml)")
    e.add_argument("--runs", type=argtypes.run_count, metavar="N",
                   help=f"runs per configuration, 1..{argtypes.MAX_RUNS}")
    e.add_argument("--workers", type=argtypes.worker_count, metavar="N",
                   help="local processes (default: cores)")
    e.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler, tcp://HOST:PORT")
    e.add_argument("--db", type=argtypes.output_file, metavar="FILE",
                   help=f"results database (default {DEFAULT_DB})")
    e.add_argument("--report", type=argtypes.output_dir, metavar="DIR",
                   help="render the report into DIR afterwards")
    e.add_argument("--json", action="store_true", help="one JSON object as the last line")
    r = sub.add_parser("report", help="render a database's tables and figures")
    r.add_argument("db", metavar="DB")
    r.add_argument("dir", type=argtypes.output_dir, metavar="DIR")
    r.add_argument("--sweep", metavar="FILE",
                   help="only this sweep file's configurations, seeds below its runs (a "
                        "database that holds several sweeps)")
    return p


def main(argv: list[str] | None = None) -> int:
    if (args := argtypes.parse_args(build_parser(), argv)) is None:
        return EXIT_BAD_INPUT
    try:
        return cmd_experiment(args) if args.command == "experiment" else cmd_report(args)
    except KeyboardInterrupt:
        print(f"guidance {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
