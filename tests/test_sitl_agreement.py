"""SITL over MAVLink and the in-process ``run_mission`` agree (issue 4), over 10 seeds.

Same configuration (robust at ratio 1:5, one target at 500 m, 400 s: ``measured_mission``,
where the bounds were measured; a lookahead plan at 20x would be late), same physics step
(the sim's 0.02 s), same camera rate and the same seeds: mean energy within 1 % and mean
observed percent within 5 points. They differ only by the float32 wire and message timing (a
plan reaches the vehicle some ticks after the instant it answers), which the planner
amplifies run by run, so the comparison is of means. At 20x: at 40x the 0.5 s deadline is
12.5 ms of wall time, and on this shared machine, running at half its usual speed, the
energy came out 1.05 % off (CI runs it since session 6). Slow (about 5 minutes): ``pytest -m
slow tests/test_sitl_agreement.py``.
"""

from __future__ import annotations

import numpy as np
import pytest
from sitl_support import measured_mission

from guidance.config import with_overrides
from guidance.mission import run_mission
from guidance.sitl import fly

pytestmark = [pytest.mark.scenario, pytest.mark.slow]

SEEDS = range(10)
SPEEDUP = 20.0


def test_sitl_agrees_with_run_mission_over_ten_seeds(tmp_path):
    cfg = measured_mission()
    ref_cfg = with_overrides(cfg, {"sim.physics_dt_s": 0.02})
    rows = []
    for seed in SEEDS:
        ref = run_mission(ref_cfg, seed)
        s = fly(cfg, seed, SPEEDUP, tmp_path / str(seed))
        rows.append((ref.energy_wh, s["energy_wh"], np.mean(ref.observed_pct),
                     np.mean(s["observed_pct"]), ref.error_m_mean, s["error_m_mean"]))
    a = np.array(rows)
    energy_ref, energy_sitl = a[:, 0].mean(), a[:, 1].mean()
    obs_ref, obs_sitl = a[:, 2].mean(), a[:, 3].mean()
    print(f"\nenergy {energy_ref:.3f} / {energy_sitl:.3f} Wh, observed {obs_ref:.1f} / "
          f"{obs_sitl:.1f} %, error median {np.median(a[:, 4]):.1f} / {np.median(a[:, 5]):.1f} m "
          f"(run_mission / SITL)")
    assert energy_sitl == pytest.approx(energy_ref, rel=0.01)
    assert abs(obs_sitl - obs_ref) <= 5.0
