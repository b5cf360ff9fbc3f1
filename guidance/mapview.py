"""A map view of one mission (east right, north up): the UAV's path, each target's true and
estimated track, and the camera footprints of the frames that saw something.

One drawing for ``guidance mission --plot FILE`` (the in-process run's history) and for
``guidance sitl``'s ``trajectory.png`` (what the sim and the daemon recorded). matplotlib is the
``plots`` extra: ``draw`` imports it and raises ImportError without it.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

COLOURS = ("tab:red", "tab:purple", "tab:orange", "tab:brown")


def draw(out: str | Path, path_ne_m: np.ndarray, truth_ne_m: np.ndarray, looks,
         title: str, est_ne_m: np.ndarray | None = None, lost_ne_m=(), rois_ne_m=()) -> Path:
    """Write the map to ``out`` (PNG) and return its path.

    path_ne_m (n, 2) UAV north/east; truth_ne_m (m, n_t, 2) true target positions;
    est_ne_m (k, n_t, 2) estimated positions or None; looks: iterable of (footprint (4, 2)
    north/east corners, seen: bool), one per camera frame (footprints with a detection are
    drawn, the others are not: a miss everywhere would hide the map); lost_ne_m: the UAV's
    path (each (j, 2)) while a track was lost, drawn over the path; rois_ne_m: the ground
    station's ROI cues (north, east).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = np.asarray(path_ne_m, dtype=float).reshape(-1, 2)
    truth = np.asarray(truth_ne_m, dtype=float)
    fig, ax = plt.subplots(figsize=(8, 8))
    for corners, seen in looks:
        if seen:
            fp = np.vstack([corners, corners[:1]])
            ax.fill(fp[:, 1], fp[:, 0], color="tab:green", alpha=0.06, lw=0)
            ax.plot(fp[:, 1], fp[:, 0], color="tab:green", alpha=0.25, lw=0.5)
    ax.plot(path[:, 1], path[:, 0], color="tab:blue", lw=1.0, label="UAV")
    ax.plot(path[0, 1], path[0, 0], "o", color="tab:blue")
    for k, seg in enumerate(lost_ne_m):
        seg = np.asarray(seg, dtype=float).reshape(-1, 2)
        ax.plot(seg[:, 1], seg[:, 0], color="tab:gray", lw=3.0, alpha=0.6,
                label="while a track was lost" if k == 0 else None)
    for k, (n, e) in enumerate(rois_ne_m):
        ax.plot(e, n, "X", color="black", ms=9, label="ROI cue" if k == 0 else None)
    for i in range(truth.shape[1]):
        c = COLOURS[i % len(COLOURS)]
        ax.plot(truth[:, i, 1], truth[:, i, 0], color=c, lw=2.0, label=f"target {i} true")
        if est_ne_m is not None and len(est_ne_m):
            e = np.asarray(est_ne_m, dtype=float)[:, i]
            ax.plot(e[:, 1], e[:, 0], ".", color=c, ms=3, alpha=0.7,
                    label=f"target {i} estimated")
    ax.plot([], [], color="tab:green", alpha=0.4, label="footprint of a detection")
    ax.set_title(title)
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)
    ax.grid(True, alpha=0.3)
    out = Path(out)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out
