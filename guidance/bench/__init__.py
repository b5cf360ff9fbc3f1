"""``guidance bench planner``: our NBO planner against the SLSQP baseline, side by side.

Three parts: ``corpus`` (the stored, seeded belief states with their reference optima:
``build_corpus``, ``save_corpus``, ``load_corpus``), ``measure`` (both planners timed and
costed on every state) and ``report`` (the summary, SPEC keys first, and the table).
``run_bench`` is the three in a row: measure the corpus, then summarise it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from guidance.bench.corpus import (
    CORPUS_PATH,
    CORPUS_VERSION,
    BenchState,
    Log,
    build_corpus,
    collect_states,
    corpus_configs,
    corpus_meta,
    cost_model,
    load_corpus,
    read_corpus,
    save_corpus,
    stderr_log,
)
from guidance.bench.measure import REL_TOL_REF, measure
from guidance.bench.report import SPEC_KEYS, format_table, summarise

__all__ = ["CORPUS_PATH", "CORPUS_VERSION", "REL_TOL_REF", "SPEC_KEYS", "BenchState",
           "build_corpus", "collect_states", "corpus_configs", "corpus_meta", "cost_model",
           "format_table", "load_corpus", "measure", "read_corpus", "run_bench", "save_corpus",
           "summarise"]


def run_bench(corpus: Sequence[BenchState], repeats: int = 5, baseline_repeats: int = 5,
              log: Log | None = stderr_log) -> dict:
    """Bench both planners on ``corpus``; the summary dict (SPEC keys and more)."""
    t0 = time.perf_counter()
    rows, thr = measure(corpus, repeats=repeats, baseline_repeats=baseline_repeats, log=log)
    out = summarise(rows, thr)
    out["repeats"], out["baseline_repeats"] = repeats, baseline_repeats
    out["bench_s"] = time.perf_counter() - t0
    return out
