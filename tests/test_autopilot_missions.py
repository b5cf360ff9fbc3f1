"""The daemon against real autopilots: ArduPlane SITL and PX4 SITL (SIH airplane) from
``../shared/``, never skipped: a missing binary fails with where to get one.

Per autopilot, one 400 s mission (the product's default: lookahead at 1:400, one target at
500 m) checked against the flight
envelope and against the bundled vehicle on the same seed, and one mission that breaks on
purpose: the pilot switches to LOITER and back, the daemon is killed (the autopilot's own
failsafe flies) and a new one takes back control, the autopilot is frozen (SIGSTOP) and the
daemon stops commanding after 1.5 s of silence and resumes. Marked ``autopilot``: run by
``.ci/run`` after the default suite (``pytest -m autopilot``).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from guidance.config import with_overrides
from guidance.sitl import default_config, fly
from guidance.sitl_autopilot import AutopilotRun, airframe_config, fly_autopilot

pytestmark = [pytest.mark.autopilot, pytest.mark.scenario]

SHARED = Path(__file__).resolve().parents[2] / "shared"
PATHS = {"arduplane": SHARED / "ardupilot" / "arduplane", "px4": SHARED / "px4"}
HINT = {"arduplane": "ArduPlane SITL: see the README's 'Real autopilots' (./waf plane)",
        "px4": "PX4 SITL: see the README's 'Real autopilots' (make px4_sitl_default)"}
# PX4's lockstep starves its links past ~5x here. ArduPlane ran at 10x until a plan's latency,
# in vehicle time, was 0.40 s at the median and 0.65 s at p90 of the 0.5 s deadline (18-22 of
# 103 plans late, the bound 20) with 10 ms of planning: the rest is wall time (the TIMESYNC
# anchor, the loop), which 10x turns into ten times as much vehicle time; 5x halves it
SPEEDUP = {"arduplane": 5.0, "px4": 5.0}
SEED = 1
# The flight envelope: the mission's 16-25 m/s on ArduPlane; the SIH airplane flies its own
# (it holds about 13.5 m/s at full throttle: guidance.sitl_autopilot.AIRFRAME_ENVELOPE).
AIRSPEED = {"arduplane": (16.0, 25.0), "px4": (9.0, 14.5)}
ALTITUDE_DEV_M = 15.0
ROLL_MAX_DEG = 32.0


def _path(vehicle: str) -> Path:
    p = PATHS[vehicle]
    if not p.exists():
        pytest.fail(f"{p} is missing: the autopilot tests need it ({HINT[vehicle]})")
    return p


def _mission(vehicle: str):
    """The mission: the product's default (lookahead at 1:400, one target at 500 m, 400 s); for
    the SIH airplane, whose
    10-13 m/s a 10 m/s target outruns, targets at 5 m/s."""
    cfg = default_config()
    return cfg if vehicle != "px4" else with_overrides(cfg, {"scenario.target_speed_m_s": 5.0})


# Tracking bounds, stated against what the bundled vehicle does on the same seed and planning
# envelope (which it flies exactly: bank at once, speed after 0.6 s + 4.5 s): the real
# autopilots' roll and speed lag what the plans assume, and measured on seed 1 they track
# worse (ArduPlane: 15-41 m mean error, 15-44 % observed, over five runs; the bundled vehicle
# 5-6 m, 70 %). The bounds: the track within the footprint's half-width on average, the
# target seen in a tenth of the frames, never lost for 100 s.
ERROR_M_MAX = 75.0
OBSERVED_PCT_MIN = 10.0
TURN_FACTOR = {"arduplane": (0.45, 0.8), "px4": (0.75, 1.1)}


@pytest.mark.parametrize("vehicle,instance", [("arduplane", 4), ("px4", 4)])
def test_a_400_s_mission_flies_the_envelope(vehicle, instance, tmp_path):
    cfg = _mission(vehicle)
    ref = fly(airframe_config(cfg, vehicle), SEED, 20.0, tmp_path / "sim")
    s = fly_autopilot(cfg, SEED, vehicle, _path(vehicle), tmp_path / vehicle,
                      speedup=SPEEDUP[vehicle], instance=instance)
    print(f"\n{vehicle}: " + json.dumps({k: s[k] for k in (
        "error_m_mean", "observed_pct", "altitude_dev_m_max", "airspeed_m_s_min",
        "airspeed_m_s_max", "roll_deg_max", "roll_err_deg_median", "roll_err_deg_p90",
        "roll_err_deg_p90_settled", "energy_wh", "energy_table_wh", "deadline_misses",
        "wall_s", "turn_fit")}) + f"; bundled vehicle: error {ref['error_m_mean']:.1f} m, observed "
        f"{ref['observed_pct'][0]:.0f} %, energy {ref['energy_wh']:.2f} Wh")
    assert not s["crashed"] and s["height_m_min"] > 400.0
    assert s["duration_s"] == pytest.approx(400.0, abs=1.0)
    assert s["handover"]["entries"] == 1 and s["handover"]["exits"] == 0
    assert s["altitude_dev_m_max"] <= ALTITUDE_DEV_M
    lo, hi = AIRSPEED[vehicle]
    assert lo <= s["airspeed_m_s_min"] and s["airspeed_m_s_max"] <= hi
    assert s["roll_deg_max"] <= ROLL_MAX_DEG
    assert s["roll_err_deg_median"] <= 3.0 and s["roll_err_deg_p90_settled"] <= 6.0
    # tracking: seen and held, within the stated bounds (the bundled vehicle's beside them)
    assert s["all_observed"] and not s["lost_at_end"]
    assert ref["all_observed"] and not ref["lost_at_end"]
    assert s["error_m_mean"] <= ERROR_M_MAX and s["observed_pct"][0] >= OBSERVED_PCT_MIN
    assert s["deadline_misses"] <= s["plans"] // 5         # as the bundled vehicle's tests
    # the daemon measured the autopilot's turn (guidance.turn_fit): ArduPlane flies about 0.6
    # of each planned turn, PX4 about 0.9 (their records of session 5, 10 seeds each)
    k = s["turn_fit"]["factor"]
    assert k is not None and TURN_FACTOR[vehicle][0] <= k <= TURN_FACTOR[vehicle][1]
    # the map messages reach the ground station's link through the autopilot (issue 13): the
    # primary track on both; ADSB_VEHICLE only on ArduPlane, since PX4 raises a traffic alert
    # for each (publish.adsb_on_px4), and PX4 then says none
    heard = s["station_heard_from_daemon"]
    print(f"{vehicle}: the ground station heard from the daemon {heard}")
    assert heard.get("CAMERA_TRACKING_GEO_STATUS", 0) >= 0.9 * 400.0
    if vehicle == "arduplane":
        assert heard.get("ADSB_VEHICLE", 0) >= 0.9 * 400.0
    else:
        assert "ADSB_VEHICLE" not in heard
        log = (tmp_path / vehicle / "autopilot" / "px4.log").read_text(errors="replace")
        assert "Traffic alert" not in log


def _daemon_log(run: AutopilotRun, n: int = 1) -> str:
    return run.daemon_file(n, "log").read_text(errors="replace")


@pytest.mark.parametrize("vehicle,instance", [("arduplane", 5), ("px4", 5)])
def test_pilot_failsafe_and_a_frozen_autopilot(vehicle, instance, tmp_path):
    cfg = _mission(vehicle)
    run = AutopilotRun(cfg, SEED, vehicle, _path(vehicle), tmp_path, instance=instance,
                       speedup=SPEEDUP[vehicle])
    try:
        run.start_mission()
        run.fly_for(30.0)
        # the pilot takes over: the daemon stops, never asks back, and resumes on GUIDED
        run.vehicle.set_mode("LOITER")
        run.fly_for(20.0)
        assert run.vehicle.mode_name() == "LOITER"
        assert "stopped commanding" in _daemon_log(run)
        run.vehicle.set_mode(run.control_mode)
        run.fly_for(20.0)
        assert _daemon_log(run).count(": commanding") == 2
        # the daemon dies: the autopilot flies on by itself; a new daemon takes it back
        run.kill_daemon()
        run.fly_for(15.0)
        run.start_daemon()
        run.wait_daemon_ready()
        run.wait_commanding(2)
        run.fly_for(20.0)
        assert ": commanding" in _daemon_log(run, 2)
        # the autopilot freezes for 3 s of wall time: the daemon stops, then flies again
        run.vehicle.pause()
        time.sleep(3.0)
        run.vehicle.resume()
        run.fly_for(20.0)
        log2 = _daemon_log(run, 2)
        assert "no telemetry for 1.5 s: stopped commanding" in log2
        assert "commanding again" in log2
        run.stop_camera()
    finally:
        run.close()
    heights = [s.altitude_m for s in run.trace if s.altitude_m is not None]
    assert min(heights[len(heights) // 2:]) > 300.0                  # never near the ground
    d2 = json.loads(run.daemon_file(2, "json").read_text())["summary"]
    print(f"\n{vehicle} faults: " + json.dumps({
        "height_m_min_second_half": round(min(heights[len(heights) // 2:]), 1),
        "height_m_min": round(min(heights), 1), "daemon2_commands_sent": d2["commands_sent"],
        "daemon2_stale_events": d2["stale_events"],
        "daemon2_deadline_misses": d2.get("deadline_misses")}))
    assert d2["commands_sent"] > 100 and d2["stale_events"] == 1
