"""The report's data model and Markdown tables, computed from the database's raw rows.

``load_entries(store)`` returns one ``Entry`` per configuration (its rows and ``Summary``),
grouped into *families*: configurations that differ only in the swept quantities the tables
lay out (mode, planner, number of targets, altitude, burn ratio). Rows of configurations
that differ in anything else (a 40 s smoke sweep beside the 400 s grid) are never merged.

Tables in the form of the paper's Tables II and III: one row per burn ratio ``lambda1 :
lambda2`` (NBO), then the % gain row, then one row per baseline; one column per altitude and
mode, the modes side by side.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

from guidance.config import config_from_dict
from guidance.experiment.stats import Summary, paired_gain, summarise
from guidance.experiment.store import Store
from guidance.models.fuel import FuelTable

SWEPT = (("mode",), ("planner", "kind"), ("planner", "lambda1"), ("planner", "lambda2"),
         ("scenario", "n_targets"), ("scenario", "altitude_m"))
MODES = ("paper", "robust", "lookahead")
BASELINE_NAMES = {
    "slsqp": "SLSQP (fmincon-like)",
    "lead_pursuit": "lead pursuit",
    "vector_field": "vector-field orbit",
    "greedy_worst": "greedy worst track",
    "straight_level": "straight & level",
}
RATIO_FREE = ("lead_pursuit", "vector_field", "greedy_worst", "straight_level")
PAPER_DURATION_S = 400.0      # paper VII: the published tables are of 400 s runs


@dataclass
class Entry:
    hash: str
    mode: str
    planner: str
    n_targets: int
    altitude_m: float
    lambda1: float
    lambda2: float
    config: dict
    rows: list
    summary: Summary
    family: int = 0

    @property
    def ratio(self) -> str:
        return f"{self.lambda1:g}:{self.lambda2:g}"

    @property
    def ratio_value(self) -> float:
        return self.lambda2 / self.lambda1 if self.lambda1 > 0 else math.inf

    @property
    def is_nbo(self) -> bool:
        return self.planner == "nbo"

    @property
    def row_label(self) -> str:
        if self.is_nbo:
            return self.ratio
        name = BASELINE_NAMES.get(self.planner, self.planner)
        return name if self.planner in RATIO_FREE else f"{name} {self.ratio}"


@dataclass
class Family:
    index: int
    differences: list          # ["scenario.duration_s = 40.0", ...] against the defaults
    entries: list = field(default_factory=list)

    @property
    def floor_wh(self) -> float:
        """The physical floor of a run: wings level at the minimum speed for the whole run
        (SPEC: 98.33 W at 16 m/s, 10.93 Wh over 400 s)."""
        cfg = self.entries[0].config
        p_w = FuelTable.paper().power_w(cfg["uav"]["min_speed_m_s"], 0.0)
        return p_w * cfg["scenario"]["duration_s"] / 3600.0

    @property
    def duration_s(self) -> float:
        return float(self.entries[0].config["scenario"]["duration_s"])

    @property
    def title(self) -> str:
        what = ", ".join(self.differences) if self.differences else "default settings"
        return f"Family {self.index + 1}: {what}"


def strip_keys(config: dict, paths) -> dict:
    """A copy of ``config`` without the keys at ``paths`` (tuples of names)."""
    c = json.loads(json.dumps(config))
    for path in paths:
        node = c
        for p in path[:-1]:
            node = node.get(p, {})
        node.pop(path[-1], None)
    return c


def _family_key(config: dict) -> str:
    return json.dumps(strip_keys(config, SWEPT), sort_keys=True)


def _differences(config: dict) -> list[str]:
    """Dotted keys (other than the swept ones) that differ from the default Config."""
    default = config_from_dict({}).to_dict()
    swept = {".".join(p) for p in SWEPT}
    out = []

    def walk(a, b, prefix):
        for k in a:
            key = f"{prefix}{k}"
            if isinstance(a[k], dict):
                walk(a[k], b.get(k, {}), key + ".")
            elif key not in swept and a[k] != b.get(k):
                out.append(f"{key} = {a[k]}")

    walk(config, default, "")
    return out


def _planner_order(planner: str) -> tuple:
    names = list(BASELINE_NAMES)
    return (names.index(planner), "") if planner in names else (len(names), planner)


def load_entries(store: Store, hashes: set[str] | None = None,
                 max_seed: int | None = None) -> list[Family]:
    """The database's configurations as families of entries; ``hashes`` (None: all) and
    ``max_seed`` (rows of seeds below it; None: all) select a sweep's part of it."""
    fams: dict[str, Family] = {}
    for c in store.configs():
        if hashes is not None and c["hash"] not in hashes:
            continue
        rows = store.rows(c["hash"], max_seed)
        if not rows:
            continue
        e = Entry(c["hash"], c["mode"], c["planner"], c["n_targets"], c["altitude_m"],
                  c["lambda1"], c["lambda2"], c["config"], rows, summarise(rows))
        key = _family_key(c["config"])
        if key not in fams:
            fams[key] = Family(0, _differences(c["config"]))
        fams[key].entries.append(e)
    ordered = sorted(fams.values(), key=lambda f: -sum(e.summary.runs for e in f.entries))
    for i, f in enumerate(ordered):
        f.index = i
        for e in f.entries:
            e.family = i
        f.entries.sort(key=lambda e: (e.n_targets, not e.is_nbo, _planner_order(e.planner),
                                      e.ratio_value,
                                      e.altitude_m, MODES.index(e.mode)
                                      if e.mode in MODES else 9))
    return ordered


# --------------------------------------------------------------------------- formatting

def fmt_num(x: float, digits: int | None = None) -> str:
    if x is None or not math.isfinite(x):
        return "—"
    if digits is None:
        digits = 2 if abs(x) < 10 else 1 if abs(x) < 1000 else 0
    return f"{x:.{digits}f}"


def fmt_pm(mean_half: tuple, digits: int | None = None) -> str:
    m, h = mean_half
    if not math.isfinite(m):
        return "—"
    if digits is None:
        digits = 2 if abs(m) < 10 else 1 if abs(m) < 1000 else 0
    if not math.isfinite(h):
        return fmt_num(m, digits)
    return f"{m:.{digits}f} ± {h:.{digits}f}"


def fmt_interval(v: tuple, digits: int | None = None) -> str:
    m, lo, hi = v
    if not math.isfinite(m):
        return "—"
    if digits is None:
        digits = 2 if abs(m) < 10 else 1 if abs(m) < 1000 else 0
    return f"{m:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


# the metrics laid out in Table II/III form: (key, title, formatter)
METRICS = (
    ("energy_wh", "Mean energy per run (Wh), mean ± 95% CI",
     lambda s: fmt_pm(s.energy_wh, 2)),
    ("error_m_mean", "Mean location error (m), mean ± 95% CI",
     lambda s: fmt_pm(s.error_m_mean, 1)),
    ("error_m_median", "Median location error (m), median [95% CI]",
     lambda s: fmt_interval(s.error_m_median, 1)),
    ("observed_pct", "Frames in which a target was observed (%, mean over targets), "
                     "mean ± 95% CI", lambda s: fmt_pm(s.observed_pct, 1)),
    ("all_observed_pct", "Runs in which every target was seen at least once (%), "
                         "[95% Wilson CI]", lambda s: fmt_interval(s.all_observed_pct, 1)),
    ("lost_at_end_pct", "Runs with a target unseen through the last 100 s (%), "
                        "[95% Wilson CI]", lambda s: fmt_interval(s.lost_at_end_pct, 1)),
)


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |",
             "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def columns(entries: list[Entry]) -> list[tuple[float, str]]:
    alts = sorted({e.altitude_m for e in entries})
    modes = [m for m in MODES if any(e.mode == m for e in entries)]
    modes += sorted({e.mode for e in entries} - set(MODES))
    return [(a, m) for a in alts for m in modes]


def row_labels(entries: list[Entry]) -> list[str]:
    nbo = sorted({(e.ratio_value, e.ratio) for e in entries if e.is_nbo})
    others = []
    for e in entries:
        if not e.is_nbo and e.row_label not in others:
            others.append(e.row_label)
    return [r for _, r in nbo] + others


def cell_map(entries: list[Entry]) -> dict:
    return {(e.row_label, e.altitude_m, e.mode): e for e in entries}


def paper_last_ratio(n_targets: int) -> float:
    """The largest lambda2 / lambda1 of the paper's grid: 20 with one target, 15 with two."""
    return 20.0 if n_targets == 1 else 15.0


def gain_cells(entries: list[Entry]) -> tuple[str, str, dict]:
    """The % gain row: 1:0 to the paper's last ratio (1:20 with one target, 1:15 with two;
    the largest ratio if that one is not there), paired on common seeds, per column. Ratios
    past the paper's grid get their rows, not the gain."""
    nbo = [e for e in entries if e.is_nbo]
    if not nbo:
        return "", "", {}
    lo = min(e.ratio_value for e in nbo)
    ends = {paper_last_ratio(e.n_targets) for e in nbo}
    values = {e.ratio_value for e in nbo}
    hi = max(ends) if len(ends) == 1 and ends <= values else max(values)
    if lo == hi:
        return "", "", {}
    lo_lab = next(e.ratio for e in nbo if e.ratio_value == lo)
    hi_lab = next(e.ratio for e in nbo if e.ratio_value == hi)
    out = {}
    for col in columns(entries):
        a = [e for e in nbo if e.ratio_value == lo and (e.altitude_m, e.mode) == col]
        b = [e for e in nbo if e.ratio_value == hi and (e.altitude_m, e.mode) == col]
        if a and b:
            out[col] = paired_gain(a[0].rows, b[0].rows)
    return f"% gain {lo_lab} → {hi_lab}", hi_lab, out


def metric_table(entries: list[Entry], key: str) -> str:
    title, fmt = next((t, f) for k, t, f in METRICS if k == key)
    cols = columns(entries)
    cells = cell_map(entries)
    header = ["Ratio / planner"] + [f"{a:g} m {m}" for a, m in cols]
    body = []
    glab, after, gains = gain_cells(entries) if key == "energy_wh" else ("", "", {})
    for lab in row_labels(entries):
        body.append([lab] + [fmt(cells[(lab, a, m)].summary) if (lab, a, m) in cells else "—"
                             for a, m in cols])
        if glab and lab == after:          # the paper's row: right after its last ratio
            body.append([glab] + [
                f"{gains[c][0]:.2f}% ± {gains[c][1]:.2f}" if c in gains
                and math.isfinite(gains[c][1]) else
                (f"{gains[c][0]:.2f}%" if c in gains else "—") for c in cols])
    return f"{title}\n\n{table(header, body)}"


def runs_table(entries: list[Entry]) -> str:
    cols = columns(entries)
    cells = cell_map(entries)
    header = ["Ratio / planner"] + [f"{a:g} m {m}" for a, m in cols]
    body = [[lab] + [str(cells[(lab, a, m)].summary.runs) if (lab, a, m) in cells else "—"
                     for a, m in cols] for lab in row_labels(entries)]
    return f"Runs per cell\n\n{table(header, body)}"


# --------------------------------------------------------------------------- the paper

# Tables II and III of the paper (mean fuel burn, Wh, 500 runs of 400 s per cell)
PAPER_TABLES = {
    1: {"ratios": ("1:0", "1:20"),
        "energy": {200.0: (12.19, 11.37), 500.0: (12.18, 11.2), 1000.0: (12.17, 11.17)},
        "gain": {200.0: 7.2, 500.0: 8.75, 1000.0: 8.95}},
    2: {"ratios": ("1:0", "1:15"),
        "energy": {500.0: (12.86, 12.12), 1000.0: (12.40, 11.5)},
        "gain": {500.0: 6.1, 1000.0: 7.8}},
}


def paper_comparison(entries: list[Entry]) -> str:
    """Our mean energies and gains beside the paper's published Tables II and III."""
    by = {(e.n_targets, e.altitude_m, e.ratio, e.mode): e for e in entries if e.is_nbo}
    modes = [m for m in MODES if any(e.mode == m for e in entries if e.is_nbo)]
    header = ["Targets", "Altitude", "Ratio", "Paper (Wh)"]
    for m in modes:
        header += [f"Ours, {m} mode", "Δ", "Δ %"]
    body = []
    for nt, tab in PAPER_TABLES.items():
        r0, r1 = tab["ratios"]
        for alt in sorted(tab["energy"]):
            for ri, r in enumerate((r0, r1)):
                pub = tab["energy"][alt][ri]
                row = [str(nt), f"{alt:g} m", r, f"{pub:.2f}"]
                for m in modes:
                    e = by.get((nt, alt, r, m))
                    if e is None:
                        row += ["—", "—", "—"]
                        continue
                    ours = e.summary.energy_wh[0]
                    row += [fmt_pm(e.summary.energy_wh, 2), f"{ours - pub:+.2f}",
                            f"{100 * (ours - pub) / pub:+.1f}%"]
                body.append(row)
            pub = tab["gain"][alt]
            row = [str(nt), f"{alt:g} m", f"% gain {r0} → {r1}", f"{pub:.2f}%"]
            for m in modes:
                a, b = by.get((nt, alt, r0, m)), by.get((nt, alt, r1, m))
                if a is None or b is None:
                    row += ["—", "—", "—"]
                    continue
                g, h, _ = paired_gain(a.rows, b.rows)
                row += [f"{g:.2f}% ± {h:.2f}" if math.isfinite(h) else f"{g:.2f}%",
                        f"{g - pub:+.2f} pp", ""]
            body.append(row)
    return table(header, body)


def compute_table(entries: list[Entry]) -> str:
    """CPU seconds per run and planning time, by mode, planner and number of targets."""
    groups: dict = {}
    for e in entries:
        groups.setdefault((e.mode, e.planner, e.n_targets), []).extend(e.rows)
    body = []
    for (mode, planner, nt), rows in sorted(groups.items()):
        cpu = [r["cpu_s"] for r in rows if r.get("cpu_s") is not None]
        wall = [r["wall_s"] for r in rows if r.get("wall_s") is not None]
        plan = sorted(r["plan_ms_median"] for r in rows if r.get("plan_ms_median") is not None)
        mean = lambda xs: sum(xs) / len(xs) if xs else math.nan  # noqa: E731
        body.append([mode, BASELINE_NAMES.get(planner, planner), str(nt), str(len(rows)),
                     fmt_num(mean(cpu), 3), fmt_num(mean(wall), 3),
                     fmt_num(plan[len(plan) // 2], 2) if plan else "—"])
    header = ["Mode", "Planner", "Targets", "Runs", "CPU s / run (mean)",
              "Wall s / run (mean)", "Plan ms (median of run medians)"]
    return table(header, body)
