"""PNG figures in the form of the paper's Figures 1 to 4, from the report's entries.

Each figure has one panel per mode (``paper`` | ``robust``, same axes): one line per
altitude through the NBO burn ratios in order, one marker shape per ratio; the baselines as
unconnected markers of their own shapes in the altitude's colour. Energy axes carry the
physical floor (wings level at 16 m/s: 10.93 Wh over 400 s). Error axes are logarithmic when the
errors span more than a factor of 20 (a lost target costs kilometres, a held one metres).
matplotlib is the ``plots`` extra: ``render_figures`` imports it and raises ImportError
without it.
"""

from __future__ import annotations

import math
from pathlib import Path

from guidance.experiment.tables import BASELINE_NAMES, MODES, Entry

RATIO_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "<", ">", "h")
BASELINE_MARKERS = {"slsqp": "*", "lead_pursuit": "$L$", "vector_field": "$V$",
                    "greedy_worst": "$G$", "straight_level": "$S$", "clairvoyant": "$C$"}
# the planners drawn as markers of their own: the baselines, and the clairvoyant bound
MARKED_NAMES = {**BASELINE_NAMES, "clairvoyant": "clairvoyant (NBO on the truth)"}
ALT_COLOURS = ("#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b")

# (file stem, x quantity, y quantity, title) for Figures 1-4 (and their median variants)
FIGURES = (
    ("error_vs_energy", "energy", "error_mean", "Average location error vs fuel burn"),
    ("error_vs_observed", "observed", "error_mean",
     "Average location error vs percent observation"),
    ("median_error_vs_energy", "energy", "error_median", "Median location error vs fuel burn"),
)
AXIS_LABEL = {
    "energy": "Mean energy per run (Wh)",
    "observed": "Frames with the target observed (%, mean over targets)",
    "error_mean": "Mean location error (m)",
    "error_median": "Median location error (m)",
}


def _value(e: Entry, q: str) -> float:
    s = e.summary
    return {"energy": s.energy_wh[0], "observed": s.observed_pct[0],
            "error_mean": s.error_m_mean[0], "error_median": s.error_m_median[0]}[q]


def render_figures(entries: list[Entry], outdir: Path, prefix: str = "",
                   floor_wh: float = math.nan) -> list[tuple]:
    """Write the figures of one family; returns [(file name, caption)]."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    out = []
    number = {("error_vs_energy", 1): 1, ("error_vs_observed", 1): 2,
              ("error_vs_energy", 2): 3, ("error_vs_observed", 2): 4}
    for n_t in sorted({e.n_targets for e in entries}):
        group = [e for e in entries if e.n_targets == n_t]
        modes = [m for m in MODES if any(e.mode == m for e in group)]
        modes += sorted({e.mode for e in group} - set(MODES))
        alts = sorted({e.altitude_m for e in group})
        ratios = sorted({(e.ratio_value, e.ratio) for e in group if e.is_nbo})
        rmark = {r: RATIO_MARKERS[i % len(RATIO_MARKERS)] for i, (_, r) in enumerate(ratios)}
        colour = {a: ALT_COLOURS[i % len(ALT_COLOURS)] for i, a in enumerate(alts)}
        baselines = [p for p in MARKED_NAMES if any(e.planner == p for e in group)]
        for stem, xq, yq, title in FIGURES:
            fig, axes = plt.subplots(1, len(modes), figsize=(6.2 * len(modes), 4.8),
                                     sharex=True, sharey=True, squeeze=False)
            ys = [_value(e, yq) for e in group if math.isfinite(_value(e, yq))]
            logy = bool(ys) and min(ys) > 0 and max(ys) / min(ys) > 20
            for ax, mode in zip(axes[0], modes, strict=True):
                for alt in alts:
                    line = sorted((e for e in group if e.is_nbo and e.mode == mode
                                   and e.altitude_m == alt), key=lambda e: e.ratio_value)
                    if line:
                        ax.plot([_value(e, xq) for e in line], [_value(e, yq) for e in line],
                                "-", color=colour[alt], lw=1.4, alpha=0.8)
                        for e in line:
                            ax.plot(_value(e, xq), _value(e, yq), ls="none",
                                    marker=rmark[e.ratio], ms=7, color=colour[alt],
                                    mec="black", mew=0.6)
                    for e in group:
                        if (not e.is_nbo and e.mode == mode and e.altitude_m == alt):
                            ax.plot(_value(e, xq), _value(e, yq), ls="none",
                                    marker=BASELINE_MARKERS.get(e.planner, "x"), ms=11,
                                    color=colour[alt], mew=0.5)
                if xq == "energy" and math.isfinite(floor_wh):
                    ax.axvline(floor_wh, color="grey", ls=":", lw=1)
                    ax.text(floor_wh, 0.02, f" floor {floor_wh:.2f} Wh", fontsize=8,
                            transform=ax.get_xaxis_transform(), va="bottom", ha="left",
                            color="grey", rotation=90)
                if logy:
                    ax.set_yscale("log")
                ax.set_title(f"{mode} mode", fontsize=11)
                ax.set_xlabel(AXIS_LABEL[xq])
                ax.grid(True, which="both", alpha=0.25)
            axes[0][0].set_ylabel(AXIS_LABEL[yq])
            handles = [Line2D([], [], color=colour[a], lw=2, label=f"{a:g} m") for a in alts]
            handles += [Line2D([], [], ls="", marker=rmark[r], color="grey", mec="black",
                               label=f"NBO {r}") for _, r in ratios]
            handles += [Line2D([], [], ls="", marker=BASELINE_MARKERS.get(p, "x"), ms=10,
                               color="black", label=MARKED_NAMES[p]) for p in baselines]
            fig.legend(handles=handles, loc="center left", bbox_to_anchor=(1.0, 0.5),
                       frameon=False, title="altitude / ratio / baseline", fontsize=9)
            tgt = f"1 UAV, {n_t} target" + ("s" if n_t > 1 else "")
            num = number.get((stem, n_t))
            head = f"Fig. {num} (paper's form). " if num else ""
            fig.suptitle(f"{head}{title}, {tgt}", fontsize=12)
            fig.tight_layout()
            fig_no = f"fig{num}_" if num else ""
            name = f"{prefix}{fig_no}{stem}_{n_t}target{'s' if n_t > 1 else ''}.png"
            fig.savefig(outdir / name, dpi=110, bbox_inches="tight")
            plt.close(fig)
            out.append((name, f"{head}{title}, {tgt}"))
    return out
