"""``guidance fit-power TLOG... --out power.yaml``: the aircraft's own power table from its logs.

Reads the logs (``guidance.power_log``), keeps the steady samples and fits Table I's form on
the grid asked for (``guidance.power_fit``: the rule and the refusal are there), prints the
rule, the table with each cell's samples and residual, and the fit's residual; then writes the
table (``guidance.power_table``) for ``fuel.table_file``. A grid with cells the flights did
not cover is refused in one line (exit 2) after the coverage is printed, unless ``--fill``,
which fills them from the fitted rows and names them in the file's ``filled``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import asdict

from guidance import argtypes
from guidance.argtypes import UsageError, json_safe
from guidance.models.fuel import TABLE_SPEED_M_S
from guidance.power_fit import FitError, PowerFit, SteadyRule, fit_table, steady_samples
from guidance.power_log import FlightLogError, read_flight_logs
from guidance.power_table import MAX_ROWS, MAX_SPEED_M_S, write_power_table

TABLE_I_BANKED_DEG = 30.0


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("tlogs", nargs="+", metavar="TLOG", help="flight logs (.tlog, as pymavlink "
                   "and guidance --tlog write them): BATTERY_STATUS, VFR_HUD and ATTITUDE")
    argtypes.add_outputs(p, {"--out": "the table to write (YAML, for fuel.table_file)"})
    p.add_argument("--speeds", type=argtypes.number_list, default=TABLE_SPEED_M_S,
                   metavar="V,V,...", help="airspeed rows of the table, m/s, increasing "
                   "(default Table I's: 14,20,25,30,35)")
    p.add_argument("--banked-deg", type=argtypes.positive_number, default=TABLE_I_BANKED_DEG,
                   metavar="DEG", help="bank of the table's second column (default 30, "
                   "Table I's)")
    rule = SteadyRule()
    p.add_argument("--window", type=argtypes.positive_number, default=rule.window_s,
                   metavar="S", help=f"steadiness window, vehicle s (default {rule.window_s:g})")
    p.add_argument("--airspeed-tol", type=argtypes.positive_number,
                   default=rule.airspeed_tol_m_s, metavar="M_S",
                   help=f"airspeed within this of its window mean (default "
                        f"{rule.airspeed_tol_m_s:g})")
    p.add_argument("--roll-tol", type=argtypes.positive_number, default=rule.roll_tol_deg,
                   metavar="DEG", help=f"roll within this of its window mean (default "
                                       f"{rule.roll_tol_deg:g})")
    p.add_argument("--climb-tol", type=argtypes.positive_number, default=rule.climb_tol_m_s,
                   metavar="M_S", help=f"|climb| at most this (default {rule.climb_tol_m_s:g})")
    p.add_argument("--min-samples", type=argtypes.positive_int, default=10, metavar="N",
                   help="steady samples a cell needs to count as covered (default 10)")
    p.add_argument("--fill", action="store_true", help="fill cells without data from the "
                   "fitted rows (extrapolated; the file names them in 'filled')")
    p.add_argument("--json", action="store_true",
                   help="print the fit as one JSON object on the last line")


def _check_grid(args) -> None:
    v = args.speeds
    if not (2 <= len(v) <= MAX_ROWS and all(b > a for a, b in zip(v, v[1:], strict=False))
            and 0 < v[0] and v[-1] <= MAX_SPEED_M_S):
        raise UsageError(f"guidance fit-power: --speeds: must be 2 to {MAX_ROWS} increasing "
                         f"airspeeds in (0, {MAX_SPEED_M_S:g}] m/s, got "
                         f"{','.join(f'{x:g}' for x in v)}")
    if not args.banked_deg < 90:
        raise UsageError(f"guidance fit-power: --banked-deg: must be < 90, got "
                         f"{args.banked_deg:g}")


def format_fit(fit: PowerFit | None, cells, rule: SteadyRule, n_steady: int,
               looked_at: int) -> str:
    lines = [rule.describe(),
             f"{n_steady} steady of {looked_at} BATTERY_STATUS samples"]
    lines.append(f"{'cell':<18}{'samples':>8}{'power W':>10}{'rms W':>8}")
    for c in cells:
        power = "-" if fit is None else f"{c.power_w:.2f}"
        note = "  (filled: no data)" if c.filled else ""
        rms = "-" if c.rms_w is None else f"{c.rms_w:.2f}"
        lines.append(f"{c.name:<18}{c.samples:>8}{power:>10}{rms:>8}{note}")
    if fit is not None:
        lines.append(f"residual: {fit.rms_w:.2f} W rms ({100 * fit.rms_w / fit.mean_power_w:.2f}"
                     f" % of the mean {fit.mean_power_w:.1f} W), {fit.max_abs_w:.2f} W at most,"
                     f" over {fit.used} samples ({fit.outside} steady ones outside the grid)")
    return "\n".join(lines)


def fit_logs(tlogs, speeds, banked_deg: float, out, rule: SteadyRule | None = None,
             min_samples: int = 10, fill: bool = False) -> dict:
    """Fit the table of ``tlogs`` on the grid, print it and write it to ``out``; the fit as
    ``--json`` prints it. ``UsageError`` (one line, after the coverage) where it cannot."""
    rule = rule or SteadyRule()
    try:
        log = read_flight_logs(tlogs)
    except FlightLogError as exc:
        raise UsageError(f"guidance fit-power: {exc}") from None
    samples = steady_samples(log, rule)
    try:
        fit = fit_table(samples, speeds, banked_deg, min_samples, fill)
    except FitError as exc:
        if exc.cells:                                # the coverage, then the refusal
            print(format_fit(None, exc.cells, rule, samples.power_w.size, samples.looked_at),
                  flush=True)
        raise UsageError(f"guidance fit-power: {exc}") from None
    print(format_fit(fit, fit.cells, rule, samples.power_w.size, samples.looked_at))
    write_power_table(out, fit.table, fit={
        "logs": len(tlogs), "rule": rule.describe(), "samples": fit.used,
        "rms_w": round(fit.rms_w, 4), "max_abs_w": round(fit.max_abs_w, 4),
        "cells": {c.name: c.samples for c in fit.cells}},
        header="power over airspeed x bank in Table I's form: guidance fit-power")
    print(f"table written to {out}")
    return {"table": fit.table.to_doc(), "rms_w": fit.rms_w, "max_abs_w": fit.max_abs_w,
            "mean_power_w": fit.mean_power_w, "samples": fit.used, "outside": fit.outside,
            "steady": int(samples.power_w.size), "looked_at": samples.looked_at,
            "cells": [asdict(c) for c in fit.cells]}


def cmd(args) -> int:
    _check_grid(args)
    rule = SteadyRule(args.window, args.airspeed_tol, args.roll_tol, args.climb_tol)
    doc = fit_logs(args.tlogs, args.speeds, args.banked_deg, args.out, rule, args.min_samples,
                   args.fill)
    if args.json:
        print(json.dumps(json_safe(doc), allow_nan=False))
    return 0
