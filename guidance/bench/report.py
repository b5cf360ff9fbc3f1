"""The planner bench's report: per-state rows summarised (median, p95, p99, max) over the
corpus and its groups (targets, altitude, in or out of view, mode), and the terminal table.

``summarise`` gives the SPEC keys (``SPEC_KEYS``) first, then the rest; ``guidance bench
planner --json`` prints that dict as it is.
"""

from __future__ import annotations

import numpy as np

from guidance.bench.measure import N_CANDIDATES

SPEC_KEYS = ("n_states", "plan_ms_median", "plan_ms_p99", "plan_ms_median_1target",
             "plan_ms_median_2targets", "baseline_ms_median", "speedup_median",
             "cost_ratio_median", "cost_ratio_p95", "baseline_cost_ratio_median",
             "candidates_per_s")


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
    ("mode lookahead", lambda r: r["mode"] == "lookahead"),
)


def _mode_figures(rows: list[dict]) -> dict:
    """Per mode: the plan times by target count and the cost ratios (issue 12's targets)."""
    out = {}
    for mode in sorted({r["mode"] for r in rows}):
        sel = [r for r in rows if r["mode"] == mode]
        one = [r["ours_ms"] for r in sel if r["n_targets"] == 1]
        two = [r["ours_ms"] for r in sel if r["n_targets"] >= 2]
        rat = [r["ours_ratio"] for r in sel]
        out[mode] = {"n_states": len(sel),
                     "plan_ms_median_1target": _q(one, 50) if one else None,
                     "plan_ms_median_2targets": _q(two, 50) if two else None,
                     "cost_ratio_median": _q(rat, 50), "cost_ratio_p95": _q(rat, 95),
                     "cost_ratio_max": float(max(rat))}
    return out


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
    out["modes"] = _mode_figures(rows)
    worst = sorted(rows, key=lambda r: -r["ours_ratio"])[:5]
    out["worst_states"] = [{k: r[k] for k in ("id", "in_view", "ours_ratio", "baseline_ratio",
                                              "ours_cost", "ref_cost")} for r in worst]
    return out



def _ratio(x: float) -> str:
    """A cost ratio in 7 characters: 3 decimals near 1, fewer digits when far off."""
    if x < 10:
        return f"{x:7.3f}"
    if x < 1000:
        return f"{x:7.1f}"
    return f"{x:7.1e}"


def _block(title: str, groups: dict, stats: tuple[str, ...], cell, last_head: str,
           last_cell) -> list[str]:
    """One block of the table: a blank line, the title over ours and the baseline, the header
    (group, n, ``stats`` for each, ``last_head``), a rule, and a row per group, where
    ``cell(g, who, stat)`` is one figure of ``who`` and ``last_cell(g)`` the last column."""
    width = 8 * len(stats) + 1
    head = "".join(f"{k:>8}" for k in stats)
    hdr = f"{'group':12} {'n':>4} |{head} |{head} |{last_head}"
    lines = ["", f"{title:18}|{'ours':^{width}}|{'baseline':^{width}}|", hdr, "-" * len(hdr)]
    for name, g in groups.items():
        ours, base = ("".join(cell(g, who, k) for k in stats) for who in ("ours", "baseline"))
        lines.append(f"{name:12} {g['n']:>4} |{ours} |{base} |{last_cell(g)}")
    return lines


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
    lines += _block("plan time, ms", groups, ("median", "p99"),
                    lambda g, who, k: f"{g[f'{who}_ms_{k}']:8.2f}",
                    f"{'speedup':>9}", lambda g: f"{g['speedup_median']:8.2f}x")
    lines += _block("cost / reference", groups, ("median", "p95", "max"),
                    lambda g, who, k: " " + _ratio(g[f"{who}_ratio_{k}"]),
                    f"{'ours<base':>10}", lambda g: f"{g['ours_better_pct']:9.0f}%")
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
    lines.append("per mode (ours): plan ms median 1 / 2 targets, cost / reference median, p95")
    for mode, f in summary["modes"].items():
        ms = " / ".join("-" if f[k] is None else f"{f[k]:.2f}"
                        for k in ("plan_ms_median_1target", "plan_ms_median_2targets"))
        lines.append(f"  {mode:10} {f['n_states']:4} states  {ms} ms  "
                     f"{f['cost_ratio_median']:.3f}, {f['cost_ratio_p95']:.3f}")
    lines.append("worst states for ours (cost / reference):")
    for w in summary["worst_states"]:
        lines.append(f"  {w['id']:30} {'in view' if w['in_view'] else 'out of view':12} "
                     f"ours {_ratio(w['ours_ratio'])}  baseline {_ratio(w['baseline_ratio'])}")
    return "\n".join(lines)
