"""Statistics of a configuration's runs: means, medians and proportions with 95% intervals.

* mean: Student-t interval, ``mean +- t(0.975, n-1) s / sqrt(n)``;
* median: the distribution-free order-statistic interval ``[x_(r), x_(n-r+1)]``, ``r`` the
  largest rank with ``P(Bin(n, 1/2) <= r - 1) <= 0.025`` (coverage >= 95%; min..max for n < 6);
* proportion (in %): Wilson score interval;
* paired gain of energy between two ratios on the same seeds:
  ``100 mean(E_a - E_b) / mean(E_a)`` with the t interval of the paired differences.
A single lost target dominates a mean (SPEC), so medians stand beside the means.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats as st

Z95 = 1.959963984540054


def mean_ci(x) -> tuple[float, float]:
    """(mean, half-width of the 95% t interval); half-width nan for n < 2."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n == 0:
        return math.nan, math.nan
    m = float(x.mean())
    if n < 2:
        return m, math.nan
    half = float(st.t.ppf(0.975, n - 1) * x.std(ddof=1) / math.sqrt(n))
    return m, half


def median_ci(x) -> tuple[float, float, float]:
    """(median, low, high) with the order-statistic 95% interval."""
    xs = np.sort(np.asarray(x, dtype=float))
    n = len(xs)
    if n == 0:
        return math.nan, math.nan, math.nan
    r = int(st.binom.ppf(0.025, n, 0.5))          # smallest k with P(B <= k) >= 0.025
    if r >= 1 and st.binom.cdf(r - 1, n, 0.5) > 0.025:
        r -= 1
    r = max(1, r)
    return float(np.median(xs)), float(xs[r - 1]), float(xs[n - r])


def prop_ci(k: int, n: int) -> tuple[float, float, float]:
    """(percent, low, high): Wilson 95% score interval, in percent."""
    if n == 0:
        return math.nan, math.nan, math.nan
    p = k / n
    z2 = Z95 * Z95
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return 100.0 * p, 100.0 * max(0.0, centre - half), 100.0 * min(1.0, centre + half)


@dataclass(frozen=True)
class Summary:
    """One configuration's runs, summarised (every interval at 95%)."""

    runs: int
    energy_wh: tuple            # (mean, half-width)
    error_m_mean: tuple         # (mean, half-width) of the per-run mean error
    error_m_median: tuple       # (median, low, high) of the per-run mean error
    observed_pct: tuple         # (mean, half-width) of the per-run mean % of frames observed
    all_observed_pct: tuple     # (%, low, high) of runs where every target was seen
    lost_at_end_pct: tuple      # (%, low, high) of runs with a target unseen the last 100 s
    plan_ms_median: float       # median over runs of the per-run median planning time
    cpu_s_mean: float           # mean CPU seconds per run (a measurement, not a result)

    def to_dict(self) -> dict:
        return asdict(self)


def summarise(rows: list[dict]) -> Summary:
    n = len(rows)
    col = lambda k: np.array([r[k] for r in rows], dtype=float)  # noqa: E731
    cpu = [r["cpu_s"] for r in rows if r.get("cpu_s") is not None]
    plan = [r["plan_ms_median"] for r in rows if r.get("plan_ms_median") is not None]
    return Summary(
        runs=n,
        energy_wh=mean_ci(col("energy_wh")),
        error_m_mean=mean_ci(col("error_m_mean")),
        error_m_median=median_ci(col("error_m_mean")),
        observed_pct=mean_ci(col("observed_pct_mean")),
        all_observed_pct=prop_ci(int(col("all_observed").sum()), n),
        lost_at_end_pct=prop_ci(int(col("lost_at_end").sum()), n),
        plan_ms_median=float(np.median(plan)) if plan else math.nan,
        cpu_s_mean=float(np.mean(cpu)) if cpu else math.nan,
    )


def paired_gain(rows_a: list[dict], rows_b: list[dict]) -> tuple[float, float, int]:
    """Energy gain of b over a in % on their common seeds: (gain, half-width, n pairs)."""
    ea = {r["seed"]: r["energy_wh"] for r in rows_a}
    eb = {r["seed"]: r["energy_wh"] for r in rows_b}
    seeds = sorted(set(ea) & set(eb))
    if not seeds:
        return math.nan, math.nan, 0
    a = np.array([ea[s] for s in seeds])
    d = a - np.array([eb[s] for s in seeds])
    m, half = mean_ci(d)
    return 100.0 * m / a.mean(), 100.0 * half / a.mean(), len(seeds)


def json_config_summary(rows: list[dict]) -> dict:
    """The per-configuration numbers of ``guidance experiment --json`` (SPEC)."""
    n = len(rows)
    if n == 0:
        return {"runs": 0, "energy_wh_mean": None, "error_m_mean": None,
                "observed_pct_mean": None, "all_observed_pct": None}
    return {
        "runs": n,
        "energy_wh_mean": float(np.mean([r["energy_wh"] for r in rows])),
        "error_m_mean": float(np.mean([r["error_m_mean"] for r in rows])),
        "observed_pct_mean": float(np.mean([r["observed_pct_mean"] for r in rows])),
        "all_observed_pct": 100.0 * sum(r["all_observed"] for r in rows) / n,
    }
