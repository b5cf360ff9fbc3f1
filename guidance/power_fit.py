"""A power table in Table I's form fitted to steady flight: ``guidance fit-power``'s core, pure.

The model is Table I's (``guidance.models.fuel``, SPEC "Fuel"), linear in its entries:

    P(V, phi) = sum_i h_i(V) [(1 - s) L_i + s B_i],   s = |phi| / phi_b,

``h_i`` the hat functions of the speed rows (linear between rows), ``L_i`` the wings-level and
``B_i`` the banked column at ``phi_b``. So the fit is linear least squares over the steady
samples, ``A x = p`` with ``A`` (m, 2n) and ``x = [L, B]`` (2n,).

The steadiness rule (``SteadyRule``): a BATTERY_STATUS sample at ``t`` is steady when, over the
window ``[t - W/2, t + W/2]`` (``window_s``, 4 s),

- the airspeed (VFR_HUD) stays within ``airspeed_tol_m_s`` (0.5 m/s) of its window mean and
  the roll (ATTITUDE) within ``roll_tol_deg`` (2 deg) of its own;
- ``|climb| <= climb_tol_m_s`` (0.5 m/s) throughout: a climb costs power no column holds;
- both are sampled throughout: no gap over ``max_gap_s`` (1 s), the window's edges counted.

Its airspeed and ``|bank|`` are the window means. Its power: the mean of voltage x current
over the window's BATTERY_STATUS samples; from a battery that sends no current, the slope of
``energy_consumed`` over the steady run it belongs to (consecutive steady samples; hJ steps
of 100 J make it coarse over a short run), else that of ``current_consumed`` times the
voltage.

Cells: each entry of the table (a speed row, level or banked) owns the samples nearest it:
airspeeds nearer its row than any other (the midpoints between rows), ``|phi|`` below half
the banked angle (level) or from it on (banked). A cell has data when it owns at least
``min_samples`` steady samples. Samples outside the grid (slower than the first row, faster
than the last, banked beyond the banked column) are not used, since the model would
extrapolate to them, and are counted.

No silent extrapolation: a cell without data is a ``FitError`` naming the cells, unless
``fill``: then a small smoothing term (second divided differences along the speed rows,
weight ``SMOOTH``) carries the fitted rows on, linearly, into the empty cells, which the
table names in ``filled``. A column with no data at all (never banked) cannot be filled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from guidance.power_log import FlightLog
from guidance.power_table import PowerTable, PowerTableError

SMOOTH = 1e-3                # weight of the smoothing rows with fill (per sample's sqrt)
SPEED_EPS_M_S = 0.1          # a sample this close past the first or last row is on it
BANK_EPS = 1e-3              # ... and |phi| / phi_b this close past 1


class FitError(ValueError):
    """The steady data cannot give the table asked for (the message says why, on one line);
    ``cells``: the coverage (each cell's samples, no power), when the grid was laid."""

    def __init__(self, message: str, cells: list[Cell] | None = None):
        super().__init__(message)
        self.cells = cells or []


@dataclass(frozen=True)
class SteadyRule:
    window_s: float = 4.0           # centred on the sample
    airspeed_tol_m_s: float = 0.5   # about the window's mean
    roll_tol_deg: float = 2.0       # likewise
    climb_tol_m_s: float = 0.5      # about zero
    max_gap_s: float = 1.0          # between telemetry samples in the window

    def describe(self) -> str:
        return (f"steady: over {self.window_s:g} s, airspeed within +-{self.airspeed_tol_m_s:g}"
                f" m/s and roll within +-{self.roll_tol_deg:g} deg of their means, |climb| <="
                f" {self.climb_tol_m_s:g} m/s, no gap over {self.max_gap_s:g} s")


@dataclass(frozen=True)
class Samples:
    """Steady samples (m,): airspeed, |bank|, power; and how many BATTERY_STATUS samples were
    looked at."""

    airspeed_m_s: np.ndarray
    bank_rad: np.ndarray
    power_w: np.ndarray
    looked_at: int


@dataclass(frozen=True)
class Cell:
    name: str                    # "level 20 m/s", "banked 25 m/s"
    speed_m_s: float
    banked: bool
    samples: int
    power_w: float
    rms_w: float | None          # of the samples it owns; None without
    filled: bool


@dataclass(frozen=True)
class PowerFit:
    table: PowerTable
    cells: list[Cell]
    rms_w: float                 # residual over the samples used
    max_abs_w: float
    mean_power_w: float
    used: int
    outside: int                 # steady samples outside the grid


# --------------------------------------------------------------------------- steady samples

def _window(t: np.ndarray, t0: float, t1: float, max_gap_s: float) -> slice | None:
    """The samples of ``t`` (sorted) in [t0, t1], if they cover it without a gap > max_gap_s."""
    i0, i1 = np.searchsorted(t, t0, "left"), np.searchsorted(t, t1, "right")
    if i1 - i0 < 2:
        return None
    gaps = np.diff(np.concatenate(([t0], t[i0:i1], [t1])))
    return slice(i0, i1) if gaps.max() <= max_gap_s else None


def _slope(t: np.ndarray, y: np.ndarray) -> float | None:
    ok = np.isfinite(y)
    if ok.sum() < 2 or np.ptp(t[ok]) <= 0:
        return None
    return float(np.polyfit(t[ok], y[ok], 1)[0])           # least squares dy/dt


def steady_samples(log: FlightLog, rule: SteadyRule = SteadyRule()) -> Samples:
    """The steady samples of every flight of ``log`` (see the module)."""
    out_v, out_b, out_p = [], [], []
    roll_tol = math.radians(rule.roll_tol_deg)
    half = rule.window_s / 2
    for f in range(log.flights):
        att = log.attitude[log.attitude[:, 0] == f]
        hud = log.hud[log.hud[:, 0] == f]
        bat = log.battery[log.battery[:, 0] == f]
        att, hud, bat = (a[np.argsort(a[:, 1], kind="stable")] for a in (att, hud, bat))
        steady = np.zeros(len(bat), dtype=bool)
        v_mean, b_mean, p_vi = (np.full(len(bat), np.nan) for _ in range(3))
        for k, t in enumerate(bat[:, 1]):
            wa = _window(att[:, 1], t - half, t + half, rule.max_gap_s)
            wh = _window(hud[:, 1], t - half, t + half, rule.max_gap_s)
            if wa is None or wh is None:
                continue
            v, climb, roll = hud[wh, 2], hud[wh, 3], att[wa, 2]
            if (np.abs(v - v.mean()).max() > rule.airspeed_tol_m_s
                    or np.abs(roll - roll.mean()).max() > roll_tol
                    or np.abs(climb).max() > rule.climb_tol_m_s):
                continue
            steady[k] = True
            v_mean[k], b_mean[k] = v.mean(), abs(roll.mean())
            wb = (bat[:, 1] >= t - half) & (bat[:, 1] <= t + half)
            vi = bat[wb, 2] * bat[wb, 3]                            # P = U I
            if np.isfinite(vi).any():
                p_vi[k] = np.nanmean(vi)
        power = p_vi.copy()
        for run in _runs(steady):                                   # no current: the slopes
            need = run[~np.isfinite(power[run])]
            if need.size == 0:
                continue
            t = bat[run, 1]
            p = _slope(t, bat[run, 4])                              # Wh/s
            p = None if p is None else p * 3600.0                   # -> W
            if p is None:
                mah = _slope(t, bat[run, 5])                        # mAh/s
                volt = np.nanmean(bat[run, 2]) if np.isfinite(bat[run, 2]).any() else None
                p = None if mah is None or volt is None else mah * 3.6 * volt   # A x V
            if p is not None:
                power[need] = p
        ok = steady & np.isfinite(power)
        out_v.append(v_mean[ok])
        out_b.append(b_mean[ok])
        out_p.append(power[ok])
    return Samples(_cat(out_v), _cat(out_b), _cat(out_p), len(log.battery))


def _cat(arrays: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(arrays) if arrays else np.zeros(0)


def _runs(mask: np.ndarray) -> list[np.ndarray]:
    """Index arrays of the runs of consecutive True in ``mask``."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    return np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)


# --------------------------------------------------------------------------- the fit

def cell_names(speed_m_s, banked: bool) -> list[str]:
    return [f"{'banked' if banked else 'level'} {v:g} m/s" for v in speed_m_s]


def _hats(v: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """h (m, n): linear interpolation weights of each airspeed between the rows."""
    n = speeds.size
    i = np.clip(np.searchsorted(speeds, v, "right") - 1, 0, n - 2)
    w = np.clip((v - speeds[i]) / (speeds[i + 1] - speeds[i]), 0.0, 1.0)
    h = np.zeros((v.size, n))
    rows = np.arange(v.size)
    h[rows, i] = 1.0 - w
    h[rows, i + 1] += w
    return h


def _smoothing(speeds: np.ndarray) -> np.ndarray:
    """Rows (2 (n - 2), 2n): second divided differences of each column, times the mean spacing
    (so in W)."""
    n = speeds.size
    hs = np.diff(speeds)
    rows = []
    for col in range(2):
        for i in range(1, n - 1):
            r = np.zeros(2 * n)
            r[col * n + i - 1] = 1.0 / hs[i - 1]
            r[col * n + i] = -1.0 / hs[i - 1] - 1.0 / hs[i]
            r[col * n + i + 1] = 1.0 / hs[i]
            rows.append(r * hs.mean())
    return np.array(rows).reshape(-1, 2 * n)


def fit_table(samples: Samples, speed_m_s, banked_deg: float, min_samples: int = 10,
              fill: bool = False) -> PowerFit:
    """Table I's form on rows ``speed_m_s`` with its banked column at ``banked_deg``, fitted
    to ``samples`` (see the module). ``FitError`` where the data cannot give it."""
    speeds = np.asarray(speed_m_s, dtype=float)
    n = speeds.size
    v, s, p = samples.airspeed_m_s, samples.bank_rad / math.radians(banked_deg), samples.power_w
    inside = ((v >= speeds[0] - SPEED_EPS_M_S) & (v <= speeds[-1] + SPEED_EPS_M_S)
              & (s <= 1.0 + BANK_EPS))
    v, s, p = v[inside], np.minimum(s[inside], 1.0), p[inside]
    if v.size == 0:
        raise FitError(f"no steady sample inside the grid ({speeds[0]:g} to {speeds[-1]:g} "
                       f"m/s, |bank| up to {banked_deg:g} deg) of {samples.airspeed_m_s.size} "
                       f"steady ones")
    h = _hats(v, speeds)
    a = np.hstack([h * (1.0 - s)[:, None], h * s[:, None]])    # P = A [L, B]
    owner = np.abs(v[:, None] - speeds[None, :]).argmin(axis=1) + n * (s >= 0.5)
    counts = np.bincount(owner, minlength=2 * n)
    names = cell_names(speeds, False) + cell_names(speeds, True)
    empty = [names[c] for c in range(2 * n) if counts[c] < min_samples]
    coverage = [Cell(names[c], float(speeds[c % n]), c >= n, int(counts[c]), math.nan, None,
                     False) for c in range(2 * n)]
    for col, what in ((0, "wings level (|bank| below"), (1, "banked (|bank| from")):
        if counts[col * n:(col + 1) * n].sum() == 0:
            raise FitError(f"no steady sample {what} {banked_deg / 2:g} deg): the "
                           f"{'banked' if col else 'level'} column cannot be fitted or filled",
                           coverage)
    if empty and not fill:
        raise FitError(f"no steady data in {len(empty)} of {2 * n} cells ({', '.join(empty)}; "
                       f"at least {min_samples} samples each): fit a grid the flights covered "
                       f"(--speeds) or fill them from the fitted rows with --fill (named in "
                       f"the file)", coverage)
    lhs, rhs = a, p
    if fill:
        smooth = _smoothing(speeds) * SMOOTH * math.sqrt(v.size)
        lhs, rhs = np.vstack([a, smooth]), np.concatenate([p, np.zeros(len(smooth))])
    if np.linalg.matrix_rank(lhs) < 2 * n:
        raise FitError("the steady data do not determine every cell (too few distinct "
                       "airspeeds or banks between rows): fit a coarser grid (--speeds)",
                       coverage)
    x = np.linalg.lstsq(lhs, rhs, rcond=None)[0]
    resid = p - a @ x
    cells = []
    for c in range(2 * n):
        mine = resid[owner == c]
        cells.append(Cell(names[c], float(speeds[c % n]), c >= n, int(counts[c]), float(x[c]),
                          float(np.sqrt(np.mean(mine ** 2))) if mine.size else None,
                          names[c] in empty))
    try:                                            # the bounds a table file is read with
        table = PowerTable.from_doc({"speed_m_s": speeds.tolist(), "level_w": x[:n].tolist(),
                                     "banked_w": x[n:].tolist(), "banked_deg": banked_deg,
                                     "filled": empty})
    except PowerTableError as exc:
        raise FitError(f"the fitted table is not a power table: {exc}") from None
    return PowerFit(table, cells, float(np.sqrt(np.mean(resid ** 2))),
                    float(np.abs(resid).max()), float(p.mean()), int(v.size),
                    int((~inside).sum()))
