"""Benchmark: the largest ``--speedup`` at which a 400 s two-target SITL mission has no late plan.

    python -m guidance.sitl_bench [--speedups 20,40,60,80,100,120] [--seed N] [--repeats N]
                                  [--report DIR] [--json]

Flies ``guidance sitl``'s mission (sim vehicle and daemon over loopback, as child processes)
with two targets at each speedup in turn and tabulates: deadline misses (plans whose latency,
from the instant they answer to their end, exceeded the daemon's 0.5 s of vehicle time), the
plan latency's median and maximum in vehicle time, the planner's wall time, the sim's stalls
(ticks it could not pace) and the speedup it achieved. A speedup passes when every repeat has
no miss and no stall (and every smaller speedup passed); the same is worked out post hoc for
deadlines of 0.25 and 1 s from the recorded latencies. The figure depends on the machine and
on what else runs on it: the command prints the load average next to it. A benchmark, not a
test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

import bridge
from guidance.config import with_overrides
from guidance.sitl import default_config, fly

BUDGETS_S = (0.25, 0.5, 1.0)     # deadlines (vehicle s) whose misses are also counted post hoc


def run(speedups: list[float], seed: int, repeats: int, report: Path) -> dict:
    cfg = with_overrides(default_config(), {"scenario.n_targets": 2})
    rows = []
    for x in speedups:
        for r in range(repeats):
            out = report / f"x{x:g}_{r}"
            s = fly(cfg, seed + r, x, out)
            lat = [p["latency_s"] for p in json.loads((out / "daemon.json").read_text())["plans"]]
            rows.append({"speedup": x, "seed": seed + r, "deadline_misses": s["deadline_misses"],
                         "misses_at": {f"{b:g}": sum(v > b for v in lat) for b in BUDGETS_S},
                         "sim_stalls": s["sim_stalls"], "speedup_achieved": s["speedup_achieved"],
                         "plan_latency_s_median": s["plan_latency_s_median"],
                         "plan_latency_s_max": s["plan_latency_s_max"],
                         "plan_ms_median": s["plan_ms_median"], "plan_ms_max": s["plan_ms_max"],
                         "energy_wh": s["energy_wh"], "observed_pct": s["observed_pct"]})
            row = rows[-1]
            print(f"speedup {x:6.1f} seed {seed + r}: {row['deadline_misses']:2d} late, "
                  f"{row['sim_stalls']:3d} stalls, achieved {row['speedup_achieved']:.1f}x, "
                  f"latency {row['plan_latency_s_median']:.3f} / {row['plan_latency_s_max']:.3f} s "
                  f"(median / max), plan {row['plan_ms_median']:.1f} / {row['plan_ms_max']:.1f} ms",
                  file=sys.stderr, flush=True)
    def largest(ok) -> float | None:
        best = None
        for x in sorted(speedups):             # the largest with every smaller one passing too
            if not all(ok(r) for r in rows if r["speedup"] == x):
                break
            best = x
        return best

    return {"max_speedup_zero_misses": largest(lambda r: r["deadline_misses"] == 0
                                               and r["sim_stalls"] == 0),
            "max_speedup_by_budget_s": {f"{b:g}": largest(
                lambda r, b=b: r["misses_at"][f"{b:g}"] == 0 and r["sim_stalls"] == 0)
                for b in BUDGETS_S},
            "runs": rows, "load_average": os.getloadavg(), "cpus": os.cpu_count()}


def main(argv: list[str] | None = None) -> int:
    bridge.enable_mavlink2()
    p = argparse.ArgumentParser(prog="python -m guidance.sitl_bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--speedups", default="20,40,60,80,100,120",
                   help="comma-separated speedups, tried in this order")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=1, help="seeds per speedup (seed, seed+1...)")
    p.add_argument("--report", help="where the runs' reports go (default: a temporary dir)")
    p.add_argument("--json", action="store_true")
    a = p.parse_args(argv)
    speedups = [float(x) for x in a.speedups.split(",") if x.strip()]
    with tempfile.TemporaryDirectory(prefix="sitl_bench_") as tmp:
        out = run(speedups, a.seed, a.repeats, Path(a.report or tmp))
    print(f"largest speedup with zero deadline misses (400 s, two targets): "
          f"{out['max_speedup_zero_misses']}; load average {out['load_average'][0]:.2f} on "
          f"{out['cpus']} CPUs")
    print("  with other deadlines: " + ", ".join(
        f"{b} s: {x}" for b, x in out["max_speedup_by_budget_s"].items()))
    if a.json:
        print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
