"""``paper`` and ``robust`` stay bit for bit as they were (the brief): six 80 s missions
against the figures the code gave before the ring and the weighted rows came in (commit
6da770f, run on this project's CI machine kind). ``lookahead`` at its defaults is held too,
so that a change to it is made on purpose, with these figures updated in the same commit.
A tolerance of 1e-12 relative leaves room for the last bit of a different BLAS, nothing more.
Lookahead's two runs go elsewhere on an AMD CPU than on the Intel one the figures were taken
on (numpy's and OpenBLAS's kernels are the CPU's; a last bit moves a chaotic run): there they
are held to that machine's figures, the same with the code of sessions 11 and 12.
"""

from pathlib import Path

import pytest

from guidance.config import config_from_dict
from guidance.mission import run_mission

# (mode, targets, altitude m, lambda2, seed, energy Wh, mean error m)
BEFORE = [
    ('paper', 1, 500.0, 0.0, 0, 2.5005616941495132, 56.988865175986746),
    ('paper', 2, 1000.0, 15.0, 1, 2.5420922482799546, 14.10014233638979),
    ('robust', 1, 200.0, 20.0, 2, 2.407100068814813, 20.414822448679246),
    ('robust', 2, 200.0, 0.0, 3, 2.634233345488184, 41.500284245730484),
    # lookahead at its defaults as of the horizon's WTP and the ring of 8 (session 10)
    ('lookahead', 1, 500.0, 400.0, 4, 2.285521720772929, 3.8768658383716073),
    ('lookahead', 2, 200.0, 400.0, 5, 2.528685379138958, 21.79223683557985),
]


# the lookahead runs on an AMD EPYC (2026-12-17; 3d147be and 3d09df3 alike)
ON_AMD = {
    ('lookahead', 1, 500.0, 400.0, 4): (2.2820014372652992, 4.205929937890579),
    ('lookahead', 2, 200.0, 400.0, 5): (2.608701802510861, 28.422555917637446),
}


def _amd() -> bool:
    try:
        return "AuthenticAMD" in Path("/proc/cpuinfo").read_text()
    except OSError:
        return False


@pytest.mark.scenario
@pytest.mark.parametrize("mode,n,alt,lambda2,seed,energy_wh,error_m", BEFORE)
def test_a_mission_flies_as_it_did(mode, n, alt, lambda2, seed, energy_wh, error_m):
    if _amd():
        energy_wh, error_m = ON_AMD.get((mode, n, alt, lambda2, seed), (energy_wh, error_m))
    cfg = config_from_dict({"mode": mode, "scenario": {"n_targets": n, "altitude_m": alt,
                            "duration_s": 80.0}, "planner": {"lambda2": lambda2}})
    r = run_mission(cfg, seed)
    assert r.energy_wh == pytest.approx(energy_wh, rel=1e-12)
    assert r.error_m_mean == pytest.approx(error_m, rel=1e-12)
