"""The summary's flight and tracking keys against hand-made records with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.flight_metrics import flight_metrics, tracking_metrics
from guidance.models.fuel import FuelTable

pytestmark = pytest.mark.unit


def _row(t, commanding=True, bank=0.0, roll=0.0, v=20.0, h=500.0, e=None, p=None):
    return {"t_s": t, "boot_s": t, "commanding": commanding, "bank_cmd_rad": bank,
            "airspeed_cmd_m_s": v, "roll_rad": roll, "airspeed_m_s": v, "height_m": h,
            "energy_wh": e, "power_w": p}


def test_window_from_the_handover_altitude_after_20_s():
    rows = [_row(i * 0.5, commanding=i >= 10, h=400.0 if i < 10 else 500.0) for i in range(200)]
    rows[30]["height_m"] = 540.0           # t = 15 s: before handover (5 s) + 20 s, not counted
    rows[60]["height_m"] = 488.0           # t = 30 s: counted
    m = flight_metrics(rows, 500.0)
    assert m["handover_t_s"] == 5.0 and m["altitude_dev_m_max"] == pytest.approx(12.0)
    assert not m["crashed"]
    rows[150]["height_m"] = 2.0
    assert flight_metrics(rows, 500.0)["crashed"]


def test_roll_errors_all_and_settled():
    """A +-0.5 rad square wave commanded every 4 s; the roll follows 0.5 s late: the samples
    at each switch see the whole reversal (1 rad), the settled ones none."""
    rows = []
    for i in range(160):                                     # 80 s at 0.5 s
        t = i * 0.5
        cmd = 0.5 if (t // 4) % 2 == 0 else -0.5
        prev = 0.5 if ((t - 0.5) // 4) % 2 == 0 else -0.5
        rows.append(_row(t, bank=cmd, roll=prev if i else cmd))
    m = flight_metrics(rows, 500.0)
    switches = sum(1 for i in range(1, 160)
                   if rows[i]["bank_cmd_rad"] != rows[i - 1]["bank_cmd_rad"])
    assert switches == 19                                    # 19 of 160 samples: > 10 %
    assert m["roll_err_deg_median"] == 0.0
    assert m["roll_err_deg_p90"] == pytest.approx(math.degrees(1.0))
    assert m["roll_err_deg_p90_settled"] == 0.0
    assert m["roll_deg_max"] == pytest.approx(math.degrees(0.5))


def test_roll_max_leaves_out_the_autopilots_own_bank_at_the_handover():
    """ArduPlane SITL hands over from its loiter at 34 deg (seen: 34.2 deg at handover, 0.6
    deg half a second later); the daemon's flight is judged from 1 s after the handover."""
    rows = [_row(i * 0.5, commanding=i >= 4, roll=math.radians(34.0 if i <= 5 else 25.0))
            for i in range(40)]
    m = flight_metrics(rows, 500.0)
    assert m["handover_t_s"] == 2.0
    assert m["roll_deg_max"] == pytest.approx(25.0)           # 34 at 2.0 and 2.5 s: not ours
    rows[7]["roll_rad"] = math.radians(33.0)                  # 3.5 s: ours, counted
    assert flight_metrics(rows, 500.0)["roll_deg_max"] == pytest.approx(33.0)


def test_energy_from_the_battery_and_from_table_one():
    rows = [_row(i * 1.0, v=16.0, roll=0.0, e=2.0 + i / 3600.0 * 50.0) for i in range(401)]
    m = flight_metrics(rows, 500.0)
    assert m["energy_wh"] == pytest.approx(50.0 * 400 / 3600.0)
    # Table I: 400 s wings level at 16 m/s is the SPEC's floor, 98.33 W -> 10.93 Wh
    assert m["energy_table_wh"] == pytest.approx(FuelTable.paper().power_w(16.0, 0.0) * 400
                                                 / 3600.0)
    assert m["energy_table_wh"] == pytest.approx(10.93, abs=0.01)
    # a battery that gives only V x I: the integral
    rows = [_row(i * 1.0, p=36.0) for i in range(101)]
    assert flight_metrics(rows, 500.0)["energy_wh"] == pytest.approx(1.0)


def test_no_handover_no_flight_keys():
    m = flight_metrics([_row(t, commanding=False) for t in range(10)], 500.0)
    assert m["handover_t_s"] is None and m["altitude_dev_m_max"] is None
    assert not m["crashed"]


def test_tracking_error_interpolates_the_truth_between_its_steps():
    """Truth steps every 2 s of a target at 10 m/s north; estimates at odd times 1 m east of
    it: the error is exactly 1 m wherever the daemon's grid lies."""
    steps = [{"t_s": 2.0 * k, "targets": [[20.0 * k, 0.0, 10.0, 0.0]]} for k in range(11)]
    frames = [{"t_s": 2.0 * k, "detected": [k % 2 == 0]} for k in range(11)]
    truth = {"summary": {"detections": [6], "observed_pct": [54.5], "t_s": 20.0, "frames": 11},
             "steps": steps, "frames": frames}
    samples = [{"boot_s": t, "means": [[10.0 * t, 1.0]]} for t in np.arange(0.37, 20.0, 2.0)]
    m = tracking_metrics(truth, {"samples": samples})
    assert m["error_samples"] == 10 and m["error_m_mean"] == pytest.approx(1.0)
    assert m["observed_pct"] == [pytest.approx(100 * 6 / 11)] and m["all_observed"]
    w = tracking_metrics(truth, {"samples": samples}, window_s=(4.0, 12.0))
    assert w["error_samples"] == 4 and w["frames"] == 5           # 4, 6, 8, 10, 12
    assert w["observed_pct"] == [pytest.approx(60.0)]
