"""The report's wind section: configurations that differ only in the wind (``scenario.
wind_speed_m_s``) and in whether the planner knows it (``planner.wind_aware``), laid out
against the wind speed (``configs/wind.yaml``).

``wind_studies(families)`` gathers the report's families into studies: families whose
configurations are the same but for the swept quantities and those two keys, with at least
two wind speeds among them. ``wind_markdown`` writes one study: per number of targets, one
table per metric (rows: planner, ratio and wind knowledge; columns: wind speed), a table of
what wind costs each planner against its own still-air row and what knowing the wind is
worth (aware against unaware on the same seeds), and a figure of median error, energy and
observed frames against wind speed.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from guidance.experiment.stats import mean_ci
from guidance.experiment.tables import METRICS, SWEPT, Entry, Family, fmt_pm, strip_keys, table

WIND_KEYS = (("scenario", "wind_speed_m_s"), ("planner", "wind_aware"))
WIND_DIFFERENCES = ("scenario.wind_", "scenario.gust_", "planner.wind_aware")
MEDIAN_ERROR_BOUND = 1.3        # issue 11: in wind, median error within 1.3x of still air
ALL_OBSERVED_POINTS = 2.0       # ... and the all-observed rate within 2 points


def wind_speed(e: Entry) -> float:
    return float(e.config["scenario"].get("wind_speed_m_s", 0.0))


def wind_aware(e: Entry) -> bool:
    return bool(e.config["planner"].get("wind_aware", True))


def variant(e: Entry, modes: int = 1) -> str:
    """The row of ``e`` in a wind table: its planner (and ratio), unaware of wind or not."""
    name = f"NBO {e.ratio}" if e.is_nbo else e.row_label
    if modes > 1:
        name = f"{name} ({e.mode})"
    return name if wind_aware(e) else f"{name}, unaware of wind"


@dataclass
class WindStudy:
    index: int
    differences: list          # of the still-air family, other than the wind keys
    entries: list

    @property
    def speeds(self) -> list[float]:
        return sorted({wind_speed(e) for e in self.entries})

    @property
    def title(self) -> str:
        rest = [d for d in self.differences if not d.startswith(WIND_DIFFERENCES)]
        return "Wind study " + str(self.index + 1) + (": " + ", ".join(rest) if rest else "")


def _is_wind(fam: Family) -> bool:
    return any(d.startswith(WIND_DIFFERENCES) for d in fam.differences)


def wind_studies(families: list[Family]) -> tuple[list[WindStudy], list[Family]]:
    """(the wind studies, the families left for the paper-form sections)."""
    groups: dict[str, list[Family]] = {}
    for f in families:
        if _is_wind(f):
            key = json.dumps(strip_keys(f.entries[0].config, SWEPT + WIND_KEYS),
                             sort_keys=True)
            groups.setdefault(key, []).append(f)
    studies, taken = [], set()
    for fams in groups.values():
        entries = [e for f in fams for e in f.entries]
        if len({wind_speed(e) for e in entries}) < 2:
            continue
        taken |= {id(f) for f in fams}
        entries.sort(key=lambda e: (e.n_targets, not e.is_nbo, e.planner, not wind_aware(e),
                                    e.ratio_value, e.mode, wind_speed(e)))
        base = min(fams, key=lambda f: wind_speed(f.entries[0]))
        studies.append(WindStudy(len(studies), base.differences, entries))
    return studies, [f for f in families if id(f) not in taken]


def _variants(entries: list[Entry]) -> list[str]:
    modes = len({e.mode for e in entries})
    out = []
    for e in entries:
        if variant(e, modes) not in out:
            out.append(variant(e, modes))
    return out


def metric_tables(entries: list[Entry], speeds: list[float]) -> list[str]:
    modes = len({e.mode for e in entries})
    cells = {(variant(e, modes), wind_speed(e)): e for e in entries}
    header = ["Planner"] + [f"wind {w:g} m/s" for w in speeds]
    out = []
    for _, title, fmt in METRICS:
        body = [[v] + [fmt(cells[(v, w)].summary) if (v, w) in cells else "—" for w in speeds]
                for v in _variants(entries)]
        out.append(f"{title}\n\n{table(header, body)}")
    body = [[v] + [str(cells[(v, w)].summary.runs) if (v, w) in cells else "—"
                   for w in speeds] for v in _variants(entries)]
    out.append(f"Runs per cell\n\n{table(header, body)}")
    return out


def _paired_observed(a: Entry, b: Entry) -> tuple[float, float, int]:
    """Mean over common seeds of (observed % of a - of b): (mean, half-width, pairs)."""
    oa = {r["seed"]: r["observed_pct_mean"] for r in a.rows}
    ob = {r["seed"]: r["observed_pct_mean"] for r in b.rows}
    seeds = sorted(set(oa) & set(ob))
    m, h = mean_ci([oa[s] - ob[s] for s in seeds])
    return m, h, len(seeds)


def cost_table(entries: list[Entry]) -> str:
    """Per wind speed and aware NBO row: its cost against still air (the issue's bounds)
    and its gain over the unaware row of the same ratio and mode on the same seeds."""
    still = {(e.planner, e.ratio, e.mode, wind_aware(e)): e for e in entries
             if wind_speed(e) == 0.0}
    header = ["Wind m/s", "Planner", "Median error m", f"× still air (≤ {MEDIAN_ERROR_BOUND:g})",
              "All observed %", f"Δ pts vs still air (≥ −{ALL_OBSERVED_POINTS:g})",
              "Energy Wh", "Unaware: median error m", "Unaware: energy Wh",
              "Observed % aware − unaware, paired"]
    body = []
    for e in entries:
        w = wind_speed(e)
        if w == 0.0 or not wind_aware(e):
            continue
        s0 = still.get((e.planner, e.ratio, e.mode, True))
        un = next((u for u in entries if not wind_aware(u) and wind_speed(u) == w
                   and (u.planner, u.ratio, u.mode) == (e.planner, e.ratio, e.mode)), None)
        med, allo = e.summary.error_m_median[0], e.summary.all_observed_pct[0]
        row = [f"{w:g}", variant(e), f"{med:.2f}"]
        if s0 is None:
            row += ["—", f"{allo:.1f}", "—"]
        else:
            ratio = med / s0.summary.error_m_median[0]
            pts = allo - s0.summary.all_observed_pct[0]
            row += [f"{ratio:.2f} {'holds' if ratio <= MEDIAN_ERROR_BOUND else 'misses'}",
                    f"{allo:.1f}", f"{pts:+.1f} "
                    f"{'holds' if pts >= -ALL_OBSERVED_POINTS else 'misses'}"]
        row.append(fmt_pm(e.summary.energy_wh, 2))
        if un is None:
            row += ["—", "—", "—"]
        else:
            m, h, n = _paired_observed(e, un)
            row += [f"{un.summary.error_m_median[0]:.2f}", fmt_pm(un.summary.energy_wh, 2),
                    f"{m:+.1f} ± {h:.1f} ({n} seeds)"]
        body.append(row)
    return table(header, body) if body else ""


# --------------------------------------------------------------------------- the figure

FIGURE_PANELS = (("error_median", "Median location error (m)"),
                 ("energy", "Mean energy per run (Wh)"),
                 ("observed", "Frames with a target observed (%)"))


def _point(e: Entry, q: str) -> tuple[float, float, float]:
    """(value, low, high) of quantity ``q`` of ``e``: its 95% interval."""
    s = e.summary
    if q == "error_median":
        return s.error_m_median
    m, h = s.energy_wh if q == "energy" else s.observed_pct
    h = h if math.isfinite(h) else 0.0
    return m, m - h, m + h


def render_wind_figure(study: WindStudy, outdir: Path, prefix: str = "") -> tuple[str, str]:
    """One PNG: a row per number of targets, a column per quantity, against wind speed, a
    line per planner (95% intervals as bars); returns (file name, caption)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n_ts = sorted({e.n_targets for e in study.entries})
    names = _variants(study.entries)
    colours = plt.get_cmap("tab10")
    fig, axes = plt.subplots(len(n_ts), len(FIGURE_PANELS), squeeze=False,
                             figsize=(5.0 * len(FIGURE_PANELS), 3.8 * len(n_ts)))
    modes = len({e.mode for e in study.entries})
    for row, n_t in zip(axes, n_ts, strict=True):
        group = [e for e in study.entries if e.n_targets == n_t]
        for ax, (q, label) in zip(row, FIGURE_PANELS, strict=True):
            for i, name in enumerate(names):
                line = sorted((e for e in group if variant(e, modes) == name), key=wind_speed)
                if not line:
                    continue
                pts = np.array([_point(e, q) for e in line])
                ws = [wind_speed(e) + 0.12 * (i - len(names) / 2) for e in line]
                ax.errorbar(ws, pts[:, 0], yerr=[pts[:, 0] - pts[:, 1], pts[:, 2] - pts[:, 0]],
                            marker="o", ms=5, lw=1.4, capsize=3, color=colours(i % 10),
                            ls="--" if "unaware" in name else "-", label=name)
            ys = [v for line in ax.lines for v in line.get_ydata() if v > 0]   # and the bars
            if q == "error_median" and ys and max(ys) / min(ys) > 20:
                ax.set_yscale("log")            # a lost target costs km, a held one metres
            if q == "observed":
                ax.set_ylim(0, 100)
            ax.set_xlabel("Wind speed (m/s), from a random direction per seed")
            ax.set_ylabel(label)
            ax.set_title(f"{n_t} target{'s' if n_t > 1 else ''}", fontsize=10)
            ax.grid(True, alpha=0.25)
            ax.set_xticks(study.speeds)
    axes[0][0].legend(fontsize=8, frameon=False)
    caption = "Median error, energy and observed frames against wind speed (95% intervals)"
    fig.suptitle(caption, fontsize=12)
    fig.tight_layout()
    name = f"{prefix}wind_error_energy.png"
    fig.savefig(outdir / name, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return name, caption


def wind_markdown(study: WindStudy, outdir: Path, prefix: str, figures: bool) -> tuple[str, list]:
    parts = [f"## {study.title}", "",
             "Every planner meets the same wind direction and targets at a given wind speed "
             "and seed (the direction is drawn per seed). Columns: the steady wind speed.", ""]
    notes = []
    for n_t in sorted({e.n_targets for e in study.entries}):
        group = [e for e in study.entries if e.n_targets == n_t]
        parts += [f"### {n_t} target{'s' if n_t > 1 else ''}", ""]
        for t in metric_tables(group, study.speeds):
            parts += [t, ""]
        cost = cost_table(group)
        if cost:
            parts += ["What wind costs each wind-aware planner against its own still-air row, "
                      "and what knowing the wind is worth against the same planner unaware "
                      "of it (same seeds):", "", cost, ""]
    if figures:
        try:
            name, caption = render_wind_figure(study, outdir, prefix)
            parts += ["### Figure", "", f"![{caption}]({name})", "", f"*{caption}*", ""]
        except ImportError:
            notes.append("figures skipped: matplotlib is not installed "
                         "(pip install 'fovtrack[plots]')")
    return "\n".join(parts), notes


def wind_summary(studies: list[WindStudy]) -> list[dict]:
    """The studies for summary.json: each configuration's wind keys and its numbers."""
    return [{"study": s.index + 1, "config_hash": e.hash, "mode": e.mode,
             "planner": e.planner, "n_targets": e.n_targets, "altitude_m": e.altitude_m,
             "lambda1": e.lambda1, "lambda2": e.lambda2, "wind_speed_m_s": wind_speed(e),
             "wind_aware": wind_aware(e), "label": variant(e), **e.summary.to_dict()}
            for s in studies for e in s.entries]
