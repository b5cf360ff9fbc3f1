"""How a mission tracked and flew: the per-run metrics of ``guidance mission``, the
experiments and ``guidance sitl``, pure. The one place they are computed.

``run_metrics``: the SPEC's tracking metrics ("Metrics per run") from arrays, what
``guidance.mission.run_mission`` (and with it every experiment row) reports.
``tracking_metrics``: the same keys for a MAVLink mission, from the truth (the sim's or the
camera's record: ``steps`` every planning step with the targets, ``frames`` with the targets
detected) and the daemon's estimates (its ``samples``, matched by vehicle boot time).
``flight_metrics``: from the daemon's flight samples (``Daemon.flight``: every 0.5 s of
vehicle time while it streams setpoints, the commanded bank and airspeed beside the measured
roll, airspeed, height above home and battery), over the mission window that starts at the
handover (the first sample in the control mode):

- ``altitude_dev_m_max``: the largest |height - mission altitude| from handover + ``settle_s``
  (20 s) on;
- ``airspeed_m_s_min`` / ``_max`` over the window, ``roll_deg_max`` (|roll|) from handover +
  ``SETTLED_S`` (1 s) on: the bank at the handover is the autopilot's own (ArduPlane SITL
  loiters at 34 deg), and rolling out of it takes about a second;
- ``roll_err_deg_median`` / ``_p90``: |commanded bank - measured roll| while commanding, and
  ``roll_err_deg_p90_settled``: the same from 1 s after each change of the commanded bank on
  (a reversal of 60 deg takes an autopilot about a second: the samples at the switch measure
  the reversal, not the tracking);
- ``energy_wh``: the vehicle's own battery (BATTERY_STATUS energy_consumed over the window,
  else the integral of voltage x current), and ``energy_table_wh``: the table ``fuel`` (the
  configuration's ``fuel.table_file``; the paper's Table I by default) integrated over the
  flown airspeed and |roll|, so the two can be set side by side;
- ``crashed``: the height fell below ``crash_height_m`` in the window (an autopilot's own
  record, where one exists, is better: the launcher's ground-station trace).
"""

from __future__ import annotations

import math

import numpy as np

from guidance.models.fuel import FuelTable

LOST_WINDOW_S = 100.0        # SPEC: lost at the end = unobserved through the last 100 s
SETTLE_S = 20.0
CRASH_HEIGHT_M = 5.0
SETTLED_S = 1.0


def run_metrics(errors_m: np.ndarray, detected: np.ndarray, frame_t_s: np.ndarray,
                end_s: float) -> dict:
    """The SPEC's tracking metrics of one run.

    ``errors_m`` (n_samples, n_t): the distance between each target's true and estimated
    position at each sample instant; ``detected`` (n_frames, n_t) bool: which targets each
    camera frame saw, at the times ``frame_t_s`` (n_frames,), increasing; ``end_s``: the end
    of the run. ``error_m_per_target`` is the time-average of the errors, ``error_m_mean``
    its mean over targets; ``observed_pct`` the percent of frames that saw each target
    (100 count / n_frames); ``all_observed``: every target seen at least once;
    ``lost_at_end``: some target unseen after ``end_s - LOST_WINDOW_S``.
    """
    n_t = detected.shape[1]
    errors_m = np.asarray(errors_m, dtype=float).reshape(-1, n_t)
    per_target = errors_m.mean(axis=0) if len(errors_m) else np.full(n_t, np.nan)
    counts = detected.sum(axis=0)                                  # (n_t,) frames that saw it
    n_frames = len(detected)
    seen_t = np.where(detected, np.asarray(frame_t_s, dtype=float)[:, None], -np.inf)
    last_seen_s = seen_t.max(axis=0) if n_frames else np.full(n_t, -np.inf)
    return {
        "error_m_mean": float(per_target.mean()),
        "error_m_per_target": [float(e) for e in per_target],
        "observed_pct": [float(100.0 * c / n_frames) for c in counts] if n_frames
        else [0.0] * n_t,
        "all_observed": bool(np.all(counts > 0)),
        "lost_at_end": bool(np.any(last_seen_s < end_s - LOST_WINDOW_S)),
    }


def tracking_metrics(truth: dict, daemon: dict,
                     window_s: tuple[float, float] | None = None) -> dict:
    """``run_metrics``' keys for a MAVLink mission, and ``n_targets``, ``error_samples`` and
    ``frames``: the errors of the daemon's samples against the truth at their times, over the
    whole record or the vehicle boot times ``window_s`` = (start, end)."""
    s = truth["summary"]
    n = len(s["detections"])
    lo, hi = window_s if window_s is not None else (-np.inf, np.inf)
    st_t = np.array([st["t_s"] for st in truth["steps"]])
    st_xy = np.array([np.array(st["targets"])[:, :2] for st in truth["steps"]]).reshape(-1, n, 2)
    errs = []
    for smp in daemon["samples"]:
        t = smp["boot_s"]
        if not (lo <= t <= hi) or len(st_t) < 1 or not st_t[0] - 1e-6 <= t <= st_t[-1] + 1e-6:
            continue
        # the truth at t: linear between the two steps around it (exact for constant
        # velocity; the daemon's grid need not be the truth's)
        j = int(np.argmin(np.abs(st_t - t)))
        if abs(st_t[j] - t) <= 1e-6:
            xy = st_xy[j]
        else:
            i = int(np.searchsorted(st_t, t))
            w = (t - st_t[i - 1]) / (st_t[i] - st_t[i - 1])
            xy = st_xy[i - 1] + w * (st_xy[i] - st_xy[i - 1])
        errs.append(np.hypot(*(np.array(smp["means"]) - xy).T))
    frames = [f for f in truth["frames"] if lo <= f["t_s"] <= hi]
    seen = np.array([f["detected"] for f in frames], dtype=bool).reshape(-1, n)
    frame_t = np.array([f["t_s"] for f in frames], dtype=float)
    m = run_metrics(np.array(errs).reshape(-1, n), seen, frame_t, min(hi, s["t_s"]))
    return {
        "error_m_mean": m["error_m_mean"], "observed_pct": m["observed_pct"],
        "n_targets": n, "error_m_per_target": m["error_m_per_target"],
        "error_samples": len(errs), "all_observed": m["all_observed"],
        "lost_at_end": m["lost_at_end"], "frames": len(frames),
    }


def _col(rows, key) -> np.ndarray:
    return np.array([np.nan if r.get(key) is None else r[key] for r in rows], dtype=float)


def flight_metrics(flight: list[dict], mission_altitude_m: float, *, settle_s: float = SETTLE_S,
                   crash_height_m: float = CRASH_HEIGHT_M,
                   fuel: FuelTable | None = None) -> dict:
    """The flight keys (see the module) from ``Daemon.flight`` rows; None where no data."""
    fuel = fuel or FuelTable.paper()
    start = next((i for i, r in enumerate(flight) if r["commanding"]), None)
    keys = ("altitude_dev_m_max", "airspeed_m_s_min", "airspeed_m_s_max", "roll_deg_max",
            "roll_err_deg_median", "roll_err_deg_p90", "roll_err_deg_p90_settled", "energy_wh",
            "energy_table_wh")
    out: dict = dict.fromkeys(keys)
    out["crashed"] = False
    out["handover_t_s"] = None
    if start is None:
        return out
    rows = flight[start:]
    t = _col(rows, "t_s")
    out["handover_t_s"] = float(t[0])
    height, airspeed, roll = _col(rows, "height_m"), _col(rows, "airspeed_m_s"), \
        _col(rows, "roll_rad")
    settled = (t >= t[0] + settle_s) & np.isfinite(height)
    if settled.any():
        out["altitude_dev_m_max"] = float(np.max(np.abs(height[settled] - mission_altitude_m)))
    if np.isfinite(height).any():
        out["crashed"] = bool(np.nanmin(height) < crash_height_m)
    if np.isfinite(airspeed).any():
        out["airspeed_m_s_min"] = float(np.nanmin(airspeed))
        out["airspeed_m_s_max"] = float(np.nanmax(airspeed))
    ours = (t >= t[0] + SETTLED_S) & np.isfinite(roll)        # rolled out of its own bank
    if ours.any():
        out["roll_deg_max"] = float(np.degrees(np.max(np.abs(roll[ours]))))
    cmd = np.array([r["commanding"] for r in rows], dtype=bool)
    bank_cmd = _col(rows, "bank_cmd_rad")
    ok = cmd & np.isfinite(roll)
    err = np.abs(bank_cmd - roll)
    if ok.any():
        out["roll_err_deg_median"] = float(np.degrees(np.median(err[ok])))
        out["roll_err_deg_p90"] = float(np.degrees(np.percentile(err[ok], 90)))
    changed = np.r_[True, np.abs(np.diff(bank_cmd)) > math.radians(1.0)]
    last_change = np.maximum.accumulate(np.where(changed, t, -np.inf))
    settled = ok & (t - last_change >= SETTLED_S)
    if settled.any():
        out["roll_err_deg_p90_settled"] = float(np.degrees(np.percentile(err[settled], 90)))
    energy = _col(rows, "energy_wh")
    power = _col(rows, "power_w")
    if np.isfinite(energy).sum() >= 2:
        e = energy[np.isfinite(energy)]
        out["energy_wh"] = float(e[-1] - e[0])
    elif np.isfinite(power).sum() >= 2:
        ok = np.isfinite(power)
        out["energy_wh"] = float(np.trapezoid(power[ok], t[ok]) / 3600.0)      # W s -> Wh
    ok = np.isfinite(airspeed) & np.isfinite(roll)
    if ok.sum() >= 2:
        p = np.array([fuel.power_w(v, abs(r)) for v, r in zip(airspeed[ok], roll[ok], strict=True)])
        out["energy_table_wh"] = float(np.trapezoid(p, t[ok]) / 3600.0)
    return out


def fmt(x: float | None, spec: str = ".1f") -> str:
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)
