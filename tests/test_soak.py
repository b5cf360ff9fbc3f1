"""The bounded soak: two hours of vehicle time at 20x, the sim and the daemon as the separate
processes ``guidance sitl`` starts, with a relay between them (``udp_fault_relay``) that drops
10 % of the datagrams each way and delays each by up to 200 ms of vehicle time (10 ms of wall
time at 20x: what a radio's jitter does to a real flight), which reorders them too.

Measured and printed: the daemon's memory (resident set) at the start and the end, what its
record holds by then (it keeps every plan, sample and flight row: the part of the growth that
is by design), the mean error, observed %, late plans (and the latency behind them), the plan
time early and late in the run, and the relay's counts. A slow test (CI
runs it; about 7 minutes of wall time).
"""

from __future__ import annotations

import json
import math
import threading
import time

import numpy as np
import pytest
from sitl_support import measured_mission
from udp_fault_relay import FaultRelay

from bridge.link import free_udp_port
from guidance.config import with_overrides
from guidance.planner import Belief, CostModel
from guidance.sitl import fly

pytestmark = [pytest.mark.scenario, pytest.mark.slow]

DURATION_S = 7200.0
SPEEDUP = 20.0
DROP = 0.10
JITTER_VEHICLE_S = 0.2


def _rss_mb(pid: int) -> float | None:
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        return None
    return None


class MemoryWatch:
    """The daemon's resident set every 2 s of wall time, from its start to its stop."""

    def __init__(self):
        self.samples: list[tuple[float, float]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, kids) -> None:
        t0 = time.monotonic()

        def watch():
            while not self._stop.is_set() and kids.daemon.poll() is None:
                mb = _rss_mb(kids.daemon.pid)
                if mb is not None:
                    self.samples.append((time.monotonic() - t0, mb))
                self._stop.wait(2.0)

        self._thread = threading.Thread(target=watch, daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)


def _kernel_ms(cfg) -> float:
    """The machine's speed now: the best of five timings of the cost kernel on one batch of
    2048 sequences (this machine is shared: its speed changes within a run)."""
    rng = np.random.default_rng(0)
    model = CostModel.from_config(cfg)
    belief = Belief(np.array([0.0, 0.0, 20.0, 0.3]), np.array([[200.0, 100.0, 5.0, 0.0]]),
                    np.eye(4)[None] * 100.0)
    controls = np.clip(rng.normal(0.0, 0.5, (2048, 6, 2)), -0.5, 0.5)
    problem = model.problem(belief)
    problem.cost(controls)
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        problem.cost(controls)
        best = min(best, time.perf_counter() - t0)
    return best * 1e3


def test_two_hours_at_20x_through_loss_and_jitter(tmp_path):
    # two hours outlast the simulated pack: its failsafe (tested in test_sim_battery) would
    # send the vehicle home at about 2,200 s, so its levels are off here
    cfg = with_overrides(measured_mission(), {"scenario.duration_s": DURATION_S,
                                            "sim.battery_low_pct": 0.0,
                                            "sim.battery_critical_pct": 0.0})
    port = free_udp_port()
    kernel_before_ms = _kernel_ms(cfg)
    watch = MemoryWatch()
    with FaultRelay(port, DROP, JITTER_VEHICLE_S / SPEEDUP, seed=7) as relay:
        try:
            s = fly(cfg, 0, SPEEDUP, tmp_path, port=port, sim_port=relay.port,
                    on_start=watch.start, backstop_s=1.6 * DURATION_S / SPEEDUP + 120.0)
        finally:
            watch.stop()
    kernel_after_ms = _kernel_ms(cfg)
    record = json.loads((tmp_path / "daemon.json").read_text())
    held = {k: len(record[k]) for k in ("plans", "samples", "flight")}
    after_s = 20.0                                      # past the imports and the warm-up
    start = next(mb for t, mb in watch.samples if t >= after_s)
    end = watch.samples[-1][1]
    peak = max(mb for _, mb in watch.samples)
    c = relay.counters
    lost = c.dropped / (c.dropped + c.relayed)
    print(f"\nsoak: {DURATION_S:.0f} s of vehicle time at {SPEEDUP:.0f}x in {s['wall_s']:.0f} s "
          f"of wall time; relay: {c.relayed} relayed, {c.dropped} dropped ({100 * lost:.1f} %), "
          f"jitter up to {JITTER_VEHICLE_S * 1e3:.0f} ms of vehicle time")
    print(f"soak: daemon memory {start:.1f} MB at {after_s:.0f} s, {end:.1f} MB at the end "
          f"(peak {peak:.1f} MB); its record then held {held['plans']} plans, "
          f"{held['samples']} samples, {held['flight']} flight rows")
    plans = record["plans"]
    lat = np.array([p["latency_s"] for p in plans if p.get("latency_s") is not None])
    ms = np.array([p["ms"] for p in plans])
    evals = np.array([p["evals"] for p in plans])
    quarter = len(ms) // 4
    first_ms, last_ms = np.median(ms[:quarter]), np.median(ms[-quarter:])
    first_ev, last_ev = np.median(evals[:quarter]), np.median(evals[-quarter:])
    print(f"soak: error {s['error_m_mean']:.1f} m, observed {s['observed_pct'][0]:.0f} %, "
          f"{s['deadline_misses']} of {s['plans']} plans late (latency median "
          f"{np.median(lat):.2f} s, p90 {np.percentile(lat, 90):.2f} s of vehicle time; link "
          f"delay {record['summary']['link_delay_s']:.2f} s); frames {s['frames']}, stale "
          f"events {s['stale_events']}, energy {s['energy_wh']:.1f} Wh")
    print(f"soak: plan time median {first_ms:.1f} ms in the first quarter, {last_ms:.1f} ms in "
          f"the last, {first_ev:.0f} and {last_ev:.0f} cost evaluations; the machine's kernel "
          f"timing {kernel_before_ms:.1f} ms before, {kernel_after_ms:.1f} ms after")
    assert s["duration_s"] == pytest.approx(DURATION_S, abs=2.0)
    assert abs(lost - DROP) < 0.01
    assert s["plans"] == pytest.approx(DURATION_S / cfg.planner.replan_period_s, abs=2)
    # late plans: at 20x the 0.5 s deadline is 25 ms of wall time, of which the relay takes
    # up to 20 ms there and back and a plan 5-25 ms, so many are late by the rule; what must
    # hold over two hours is that nothing stalls and a plan's work does not grow (its wall
    # time follows the shared machine's speed, which the kernel timings beside it show)
    assert np.percentile(lat, 90) <= SOAK_LATENCY_P90_S
    assert last_ev <= 1.1 * first_ev
    assert s["all_observed"] and not s["lost_at_end"]
    assert s["observed_pct"][0] >= SOAK_OBSERVED_PCT_MIN
    assert s["error_m_mean"] <= SOAK_ERROR_M_MAX
    # memory: what is not the record's by-design growth stays flat
    assert end - start <= SOAK_GROWTH_MB_MAX


# Bounds, against the clean 400 s mission of the same seed at 20x (the bundled vehicle: a
# mean error of 2-8 m and 60-88 % observed over the 10-seed table): with a tenth of each
# frame's two messages lost a fifth of the frames are lost, so a fifth fewer observations
# and the error a few metres more at most. Memory: the record's rows are about 1 kB each.
SOAK_OBSERVED_PCT_MIN = 40.0
SOAK_ERROR_M_MAX = 25.0
SOAK_GROWTH_MB_MAX = 40.0
SOAK_LATENCY_P90_S = 2.0          # four deadlines: at 20x a 25 ms plan is 0.5 s itself
