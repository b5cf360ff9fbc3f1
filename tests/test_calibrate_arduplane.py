"""The aircraft's own power curve from a real autopilot: ``guidance sitl --calibrate`` flies
``guidance calibrate`` on ArduPlane SITL (``../shared/ardupilot``, never skipped) and fits
its log.

Oracle: ArduPlane's own battery (SITL's battery model, not Table I). The table is fitted
from the steady samples only; over the whole sweep, turns and speed changes included, it must
give the energy ArduPlane's BATTERY_STATUS integrates to. Marked ``autopilot``.
"""

from __future__ import annotations

import json
import math
import re

import numpy as np
import pytest
from test_autopilot_missions import _path

from guidance.cli import main
from guidance.models.fuel import FuelTable
from guidance.power_log import read_flight_logs
from guidance.power_table import read_power_table

pytestmark = [pytest.mark.autopilot, pytest.mark.scenario]

RESIDUAL_OF_MEAN = 0.02         # the fit's rms residual, as a share of the mean power
ENERGY_REL = 0.03               # the table's energy over the sweep against the battery's


def test_a_calibration_flight_on_arduplane_fits_a_table_its_battery_agrees_with(
        tmp_path, capsys):
    report = tmp_path / "cal"
    code = main(["sitl", "--calibrate", "--vehicle", "arduplane", "--ardupilot",
                 str(_path("arduplane")), "--instance", "2", "--report", str(report),
                 "--json"])
    out = capsys.readouterr().out
    assert code == 0, out
    doc = json.loads(out.strip().splitlines()[-1])
    print("\n" + "\n".join(line for line in out.splitlines()[:-1]))
    cells = doc["cells"]
    assert len(cells) == 10 and all(c["samples"] >= 10 and not c["filled"] for c in cells)
    assert doc["rms_w"] <= RESIDUAL_OF_MEAN * doc["mean_power_w"], doc["rms_w"]
    table = read_power_table(report / "power.yaml")
    assert list(table.speed_m_s) == pytest.approx(doc["speeds_m_s"])
    assert np.all(np.diff(table.level_w) > 0), table.level_w     # TECS: more speed, more power

    # the whole sweep, transients and all: the table against ArduPlane's battery
    log = read_flight_logs([str(report / "calibration.tlog")])
    t0, t1 = (float(x) for x in re.findall(r"t=([\d.]+) s: sweep (?:of|done)",
                                           (report / "calibrate.log").read_text()))
    b, hud, att = log.battery, log.hud, log.attitude
    m = (b[:, 1] >= t0) & (b[:, 1] <= t1)
    t = b[m, 1]
    battery_j = np.trapezoid(b[m, 2] * b[m, 3], t)
    fuel = FuelTable.of(table)
    v = np.interp(t, hud[:, 1], hud[:, 2])
    roll = np.interp(t, att[:, 1], np.abs(att[:, 2]))
    table_j = np.trapezoid([fuel.power_w(vi, ri) for vi, ri in zip(v, roll, strict=True)], t)
    extra_w = np.round(np.subtract(table.banked_w, table.level_w), 2).tolist()
    print(f"sweep {t1 - t0:.0f} s: battery {battery_j / 3600:.3f} Wh, table "
          f"{table_j / 3600:.3f} Wh ({100 * (table_j / battery_j - 1):+.2f} %); banked 30 deg "
          f"over level: {extra_w} W; max roll {math.degrees(roll.max()):.1f} deg")
    assert t1 - t0 == pytest.approx(doc["sweep_s"], abs=1.0)
    assert table_j == pytest.approx(battery_j, rel=ENERGY_REL)
