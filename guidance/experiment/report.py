"""The experiment report: ``render_report(store, DIR)`` writes ``DIR/README.md`` (tables in
the form of the paper's Tables II and III, extended; our numbers beside the published ones;
checks of the claims the experiments test), the PNG figures (Figures 1 to 4 and median
variants) and ``DIR/summary.json`` (every number of the tables, machine-readable), all from
the database's raw rows. Re-rendering never runs anything: ``guidance report DB DIR``.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from guidance.argtypes import json_safe
from guidance.experiment.figures import render_figures
from guidance.experiment.stats import prop_ci
from guidance.experiment.store import Store
from guidance.experiment.sweep import ExperimentError, Sweep
from guidance.experiment.tables import (
    BASELINE_NAMES,
    METRICS,
    PAPER_DURATION_S,
    Entry,
    Family,
    compute_table,
    load_entries,
    metric_table,
    paper_comparison,
    paper_last_ratio,
    runs_table,
)
from guidance.experiment.wind_report import wind_markdown, wind_studies, wind_summary


def _date(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M", time.localtime(t))


def sweeps_section(store: Store) -> str:
    seen: dict = {}
    sweeps = store.sweeps()
    for s in sweeps:
        key = (s["name"], s["command"], s["executor"], s["machine"], s["code"])
        if key not in seen:
            seen[key] = dict(s, times=0)
        seen[key]["times"] += 1
    lines = ["| Sweep | Command | Executor | Machine | Code | First run | Invocations |",
             "|---|---|---|---|---|---|---:|"]
    for s in seen.values():
        lines.append(f"| {s['name']} | `{s['command']}` | {s['executor']} | {s['machine']} "
                     f"| {s['code']} | {_date(s['started_unix'])} | {s['times']} |")
    codes = sorted({s["code"] for s in sweeps})
    if len(codes) > 1:
        lines += ["", f"Note: these rows were written by {len(codes)} versions of the code "
                      f"({', '.join(codes)}); rows of a configuration are kept across code "
                      "changes, so start a new database when the models or planner change."]
    return "\n".join(lines)


# --------------------------------------------------------------------------- checks

def _nbo(entries, **kw) -> list[Entry]:
    return [e for e in entries if e.is_nbo and all(getattr(e, k) == v for k, v in kw.items())]


def check_trend(entries: list[Entry]) -> list[str]:
    """Mean energy falls as lambda2 grows over the paper's ratios, per mode, number of targets
    and altitude; ratios past the paper's grid are listed after the verdict."""
    out = []
    keys = sorted({(e.mode, e.n_targets, e.altitude_m) for e in entries if e.is_nbo})
    for mode, nt, alt in keys:
        every = sorted(_nbo(entries, mode=mode, n_targets=nt, altitude_m=alt),
                       key=lambda e: e.ratio_value)
        line = [e for e in every if e.ratio_value <= paper_last_ratio(nt)]
        beyond = [e for e in every if e.ratio_value > paper_last_ratio(nt)]
        if len(line) < 2:
            continue
        es = [e.summary.energy_wh[0] for e in line]
        ups = [f"{a.ratio} → {b.ratio} (+{eb - ea:.3f} Wh)"
               for a, b, ea, eb in zip(line, line[1:], es, es[1:], strict=False) if eb > ea]
        gain = 100 * (es[0] - es[-1]) / es[0]
        verdict = "falls monotonically" if not ups else f"rises at {', '.join(ups)}"
        past = ""
        if beyond:
            past = "; past the paper's ratios: " + ", ".join(
                f"{e.ratio} {e.summary.energy_wh[0]:.2f} Wh" for e in beyond)
        out.append(f"{mode} mode, {nt} target{'s' if nt > 1 else ''}, {alt:g} m: "
                   f"{es[0]:.2f} → {es[-1]:.2f} Wh ({line[0].ratio} → {line[-1].ratio}, "
                   f"gain {gain:.1f}%), {verdict}{past}")
    return out


def check_floor(entries: list[Entry], floor_wh: float) -> str:
    lowest = min(((r["energy_wh"], e) for e in entries for r in e.rows), key=lambda t: t[0],
                 default=None)
    if lowest is None:
        return "no runs"
    wh, e = lowest
    nbo = [r["energy_wh"] for x in entries if x.is_nbo for r in x.rows]
    nbo_min = f"; lowest NBO run {min(nbo):.3f} Wh" if nbo else ""
    ok = "at or above" if wh >= floor_wh - 1e-9 else "BELOW"
    return (f"lowest run energy {wh:.3f} Wh ({e.row_label}, {e.mode} mode, "
            f"{e.altitude_m:g} m){nbo_min}: {ok} the physical floor of {floor_wh:.3f} Wh "
            f"(wings level at the minimum speed throughout)")


def check_modes(entries: list[Entry]) -> list[str]:
    """Robust median error <= paper median error at equal ratio (where both exist)."""
    worse, n = [], 0
    for p in _nbo(entries, mode="paper"):
        r = [e for e in _nbo(entries, mode="robust", n_targets=p.n_targets,
                             altitude_m=p.altitude_m) if e.ratio == p.ratio]
        if not r:
            continue
        n += 1
        mp, mr = p.summary.error_m_median[0], r[0].summary.error_m_median[0]
        if mr > mp:
            worse.append(f"{p.n_targets} target(s), {p.altitude_m:g} m, {p.ratio}: robust "
                         f"{mr:.1f} m > paper {mp:.1f} m")
    if n == 0:
        return []
    if not worse:
        return [f"robust median error <= paper median error in all {n} cells of equal ratio"]
    return [f"robust median error > paper median error in {len(worse)} of {n} cells: "
            + "; ".join(worse)]


def check_baselines(entries: list[Entry], mode: str = "robust") -> str:
    """Per (targets, altitude): which NBO ratios of ``mode`` are at least as good as each
    baseline (the baselines fly robust mode's tracker) in both mean energy and median error,
    and whether one ratio beats them all."""
    base = [e for e in entries if e.planner in BASELINE_NAMES and e.mode == "robust"]
    if not base or not _nbo(entries, mode=mode):
        return ""
    names = [p for p in BASELINE_NAMES if any(e.planner == p for e in base)]
    header = ["Targets", "Altitude"] + [BASELINE_NAMES[p] for p in names] + \
        ["one ratio beats all but the floor"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for nt, alt in sorted({(e.n_targets, e.altitude_m) for e in base}):
        nbo = sorted(_nbo(entries, mode=mode, n_targets=nt, altitude_m=alt),
                     key=lambda e: e.ratio_value)
        row = [str(nt), f"{alt:g} m"]
        common = None
        for p in names:
            b = [e for e in base if e.planner == p and e.n_targets == nt and e.altitude_m == alt]
            if not b:
                row.append("—")
                continue
            eb, mb = b[0].summary.energy_wh[0], b[0].summary.error_m_median[0]
            wins = [e.ratio for e in nbo if e.summary.energy_wh[0] <= eb
                    and e.summary.error_m_median[0] <= mb]
            if wins:
                row.append(", ".join(wins))
            elif nbo:
                best = min(nbo, key=lambda e: e.summary.energy_wh[0])
                row.append(f"none (baseline {eb:.2f} Wh, {mb:.1f} m; NBO {best.ratio} "
                           f"{best.summary.energy_wh[0]:.2f} Wh, "
                           f"{best.summary.error_m_median[0]:.1f} m)")
            else:
                row.append("no NBO rows")
            if p != "straight_level":
                common = set(wins) if common is None else common & set(wins)
        row.append(", ".join(e.ratio for e in nbo if e.ratio in common) if common else "none")
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines)


def check_clairvoyant_share(entries: list[Entry]) -> str:
    """Two or more targets, per altitude: the runs in which every target was seen at least once
    in the last 100 s (no ``lost_at_end``), for the clairvoyant (NBO on the true targets) and
    for each NBO cell of the same mode and ratio, and that figure as a share of the
    clairvoyant's."""
    clair = [e for e in entries if e.planner == "clairvoyant" and e.n_targets >= 2]
    if not clair:
        return ""

    def kept(e: Entry) -> tuple[float, float, float]:
        return prop_ci(sum(not r["lost_at_end"] for r in e.rows), len(e.rows))

    lines = ["Every target seen at least once in the last 100 s, against the clairvoyant of the "
             "same mode and ratio (share = ours / the clairvoyant's)", "",
             "| Targets | Altitude | Mode | Ratio | Runs | Clairvoyant (%) [95% CI] | NBO (%) "
             "[95% CI] | Share |", "|---|---|---|---|---:|---:|---:|---:|"]
    for c in sorted(clair, key=lambda e: (e.n_targets, e.altitude_m, e.mode, e.ratio_value)):
        ours = [e for e in _nbo(entries, mode=c.mode, n_targets=c.n_targets,
                                altitude_m=c.altitude_m) if e.ratio == c.ratio]
        pc, lo_c, hi_c = kept(c)
        for e in ours:
            po, lo, hi = kept(e)
            share = f"{100 * po / pc:.0f} %" if pc > 0 else "—"
            lines.append(f"| {c.n_targets} | {c.altitude_m:g} m | {c.mode} | {c.ratio} | "
                         f"{len(e.rows)} / {len(c.rows)} | {pc:.1f} [{lo_c:.1f}, {hi_c:.1f}] | "
                         f"{po:.1f} [{lo:.1f}, {hi:.1f}] | {share} |")
    return "\n".join(lines)


def check_two_targets_low(entries: list[Entry]) -> str:
    """Percent of runs that saw both targets, two targets at the lowest altitude."""
    two = [e for e in entries if e.n_targets >= 2]
    if not two:
        return ""
    alt = min(e.altitude_m for e in two)
    cells = sorted((e for e in two if e.altitude_m == alt),
                   key=lambda e: (not e.is_nbo, e.planner, e.ratio_value, e.mode))
    lines = [f"Two targets at {alt:g} m: runs in which every target was seen",
             "", "| Ratio / planner | Mode | Runs | Both seen (%) [95% CI] |",
             "|---|---|---:|---:|"]
    for e in cells:
        k = sum(r["all_observed"] for r in e.rows)
        p, lo, hi = prop_ci(k, len(e.rows))
        lines.append(f"| {e.row_label} | {e.mode} | {len(e.rows)} | {p:.1f} [{lo:.1f}, "
                     f"{hi:.1f}] |")
    return "\n".join(lines)


# --------------------------------------------------------------------------- the document

def _family_markdown(fam: Family, outdir: Path, prefix: str, figures: bool) -> tuple[str, list]:
    parts = [f"## {fam.title}", ""]
    notes = []
    for nt in sorted({e.n_targets for e in fam.entries}):
        group = [e for e in fam.entries if e.n_targets == nt]
        table_no = {1: "II", 2: "III"}.get(nt)
        parts += [f"### {nt} target{'s' if nt > 1 else ''}"
                  + (f" (the paper's Table {table_no}, extended)" if table_no else ""), ""]
        for key, _, _ in METRICS:
            parts += [metric_table(group, key), ""]
        parts += [runs_table(group), ""]
    parts += ["### Our numbers next to the paper's Tables II and III", ""]
    if fam.duration_s != PAPER_DURATION_S:
        parts += [f"Not comparable: these runs last {fam.duration_s:g} s, the paper's "
                  f"{PAPER_DURATION_S:g} s.", ""]
    elif fam.differences:
        parts += ["Not comparable: these runs differ from the paper's settings in "
                  + ", ".join(f"`{d}`" for d in fam.differences) + ".", ""]
    else:
        parts += ["Paper: 500 runs of 400 s per cell. Δ = ours − paper; gains are paired on "
                  "common seeds (± 95% CI).", "", paper_comparison(fam.entries), ""]
    parts += ["### Checks", ""]
    for line in check_trend(fam.entries):
        parts.append(f"- Trend: {line}")
    parts.append(f"- Floor: {check_floor(fam.entries, fam.floor_wh)}")
    for line in check_modes(fam.entries):
        parts.append(f"- Modes: {line}")
    parts.append("")
    for mode in ("robust", "lookahead"):
        bl = check_baselines(fam.entries, mode)
        if bl:
            parts += [f"{mode.capitalize()} NBO ratios at least as good as each baseline in "
                      "both mean energy and median error (straight & level is the energy "
                      "floor: nothing that manoeuvres beats it in energy, so it is left out of "
                      "the last column):", "", bl, ""]
    for table in (check_two_targets_low(fam.entries), check_clairvoyant_share(fam.entries)):
        if table:
            parts += [table, ""]
    if figures:
        try:
            figs = render_figures(fam.entries, outdir, prefix, fam.floor_wh)
        except ImportError:
            figs = []
            notes.append("figures skipped: matplotlib is not installed "
                         "(pip install 'fovtrack[plots]')")
        if figs:
            parts += ["### Figures", ""]
            for name, caption in figs:
                parts += [f"![{caption}]({name})", "", f"*{caption}*", ""]
    parts += ["### Compute", "", compute_table(fam.entries), ""]
    return "\n".join(parts), notes


def summary_document(families: list[Family], studies: list | None = None) -> dict:
    out = []
    for fam in families:
        for e in fam.entries:
            out.append({"family": fam.index + 1, "config_hash": e.hash, "mode": e.mode,
                        "planner": e.planner, "n_targets": e.n_targets,
                        "altitude_m": e.altitude_m, "lambda1": e.lambda1,
                        "lambda2": e.lambda2, "label": e.row_label,
                        **e.summary.to_dict()})
    doc = {"families": [{"family": f.index + 1, "differences": f.differences}
                        for f in families], "configs": out}
    if studies:
        doc["wind"] = wind_summary(studies)
    return doc


def render_report(store: Store, outdir: str | Path, figures: bool = True,
                  sweep: Sweep | None = None) -> Path:
    """Render the report of everything in ``store`` into ``outdir``, or of ``sweep``'s part
    of it (its configurations, seeds below its ``runs``); returns README.md's path."""
    if sweep is None:
        families = load_entries(store)
        if not families:
            raise ExperimentError(f"{store.path}: no runs in the database yet")
    else:
        families = load_entries(store, {c.hash for c in sweep.configs}, sweep.runs)
        if not families:
            raise ExperimentError(f"{store.path}: no runs of {sweep.path}'s configurations "
                                  "in the database yet")
    out = Path(outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ExperimentError(f"{outdir}: cannot create the report directory "
                              f"({exc.strerror})") from None
    n_rows = sum(e.summary.runs for f in families for e in f.entries)
    n_cfg = sum(len(f.entries) for f in families)
    source = f"`{store.path}`"
    if sweep is not None:
        source += (f", the part of it that is `{sweep.path}` ({sweep.name}: "
                   f"{len(sweep.configs)} configurations x seeds 0-{sweep.runs - 1}, "
                   f"{n_rows} of its {sweep.n_runs} runs present)")
    doc = ["# Experiment report", "",
           f"Rendered from {source}: {n_rows} runs of {n_cfg} configurations. "
           "Every table and figure below is computed from the database's raw rows "
           "(`summary.json` holds the same numbers); intervals are 95%: Student-t for means, "
           "order statistics for medians, Wilson for percentages of runs.", "",
           "## Sweeps in this database", "", sweeps_section(store), ""]
    if sweep is not None:
        doc += ["A configuration's rows are shared by every sweep that lists it, so the rows "
                "of this part may come from any of these invocations.", ""]
    notes = []
    studies, paper_form = wind_studies(families)
    for fam in paper_form:
        prefix = "" if fam.index == 0 else f"family{fam.index + 1}_"
        text, n = _family_markdown(fam, out, prefix, figures)
        doc += [text, ""]
        notes += n
    for study in studies:
        text, n = wind_markdown(study, out, "" if study.index == 0
                                else f"study{study.index + 1}_", figures)
        doc += [text, ""]
        notes += n
    if notes:
        doc += ["## Notes", ""] + [f"- {n}" for n in sorted(set(notes))] + [""]
    index = out / "README.md"
    index.write_text("\n".join(doc))
    (out / "summary.json").write_text(json.dumps(json_safe(summary_document(paper_form, studies)),
                                                 indent=1, allow_nan=False))
    return index
