"""Scripted missions: ``guidance sitl`` end to end, and the same mission in process.

The two-target mission and the commands are processes over loopback UDP, bounded in vehicle
time (``scenario.duration_s``) and by ``fly``'s wall-clock backstop (``SitlTimeout``); the
one-target mission runs the same sim server and daemon in this process on a loopback net and a
fake clock (``tests/loopback_sitl.py``), the same run on any machine. Expected figures, stated
here and checked below (seeds fixed), on the product's default (lookahead at 1:400): one
target, 120 s: every target seen, mean error under 20 m, seen in at least 40 % of frames,
energy within 6 % of ``run_mission`` with the same seed, physics step (0.02 s) and camera
rate, and the energy spent turning (above straight-and-level flight at the speeds flown, 4-6
% of the whole) within 1 % of the whole; two targets: both seen, mean error under 40 m, each
in at least 15 % of frames, energy within 6 %, turning within 2.5 % of the whole. (One SITL
run differs from ``run_mission`` and from another SITL run of the same seed by message
timing, and the planner amplifies tiny differences; tests/test_sitl_agreement.py compares
means over seeds.)
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import env, read_tlog, turning_energy_wh

from guidance import cli, sitl
from guidance.config import with_overrides
from guidance.mission import run_mission
from guidance.sitl import default_config, fly, plot, summarise

pytestmark = pytest.mark.scenario

DURATION_S = 120.0
SPEEDUP = 10.0                 # plans take 12-40 ms of wall time here (numba 0.68: 384k
#                                candidates/s): at 20x that is 0.25-0.8 s of the 0.5 s deadline
TWO_TARGET_SPEEDUP = 5.0       # two-target plans take 21-27 ms at the median on a quiet machine,
#                                half of 10x's 50 ms; beside the rest of the suite on 2 cores
#                                CI saw 9 of 30 late at 10x: 5x gives them 100 ms
SPEC_KEYS = ("duration_s", "speedup", "energy_wh", "error_m_mean", "observed_pct",
             "commands_sent", "plans", "plan_ms_median", "deadline_misses")


def _cfg(n_targets: int):
    return with_overrides(default_config(), {"scenario.duration_s": DURATION_S,
                                             "scenario.n_targets": n_targets})


def _reference(cfg, seed):
    return run_mission(with_overrides(cfg, {"sim.physics_dt_s": 0.02}), seed, record=True)


def _turning_wh(energy_wh: float, speeds_m_s, cfg) -> float:
    return turning_energy_wh(energy_wh, speeds_m_s, cfg.planner.step_s)


def _check_energy(s: dict, sim: dict, ref, cfg, turn_of_whole: float) -> None:
    """Energy within 6 % of run_mission's, and the part spent turning within ``turn_of_whole``
    of the whole (6 % of the whole would let straight-and-level flight through). Turning is
    8-12 % of the whole in robust at 1:5, where these bounds were first 10 and 25 % of the
    turning part, and 4.5-6 % in lookahead at 1:400, which flies straighter; the same
    missions over MAVLink and in process part by chaos, seed 1-4 by 0.005-0.04 Wh of 3.5 in
    either mode, so the bound is put on the whole, as large as it was (1 and 2.5 %)."""
    assert s["energy_wh"] == pytest.approx(ref.energy_wh, rel=0.06)
    turn_ref = _turning_wh(ref.energy_wh, ref.history["uav"][:, 2], cfg)
    assert turn_ref > 0.03 * ref.energy_wh                 # it turns: level flight would be 0
    turn = _turning_wh(s["energy_wh"], [x["uav"][2] for x in sim["steps"]], cfg)
    assert turn == pytest.approx(turn_ref, abs=turn_of_whole * ref.energy_wh)


def _common_checks(s: dict, cfg) -> None:
    assert s["duration_s"] == pytest.approx(DURATION_S)
    assert s["plans"] == DURATION_S / cfg.planner.replan_period_s
    assert s["deadline_misses"] <= s["plans"] // 5          # a loaded machine may be late
    assert 0.9 * 10 * DURATION_S <= s["commands_sent"] <= 10 * DURATION_S + 5
    assert s["error_samples"] == DURATION_S / cfg.planner.step_s
    assert s["loiter_entries"] == 0 and s["stale_events"] == 0
    assert s["frames_tracked"] == s["frames"] == DURATION_S / cfg.camera.frame_period_s
    assert s["energy_reported_wh"] == pytest.approx(s["energy_wh"], abs=1.5 / 36)   # whole hJ
    assert sum(s["link_bad"].values()) == 0 and not s["rejected_fields"]


def test_one_target_mission_in_process():
    cfg = _cfg(1)
    with LoopbackSitl(cfg, 1, speedup=SPEEDUP) as rig:
        rig.fly()
    sim = rig.sim_record()
    s = summarise(sim, rig.daemon_record(), SPEEDUP, cfg.scenario.altitude_m)
    ref = _reference(cfg, 1)
    _common_checks(s, cfg)
    assert s["all_observed"] and s["error_m_mean"] < 20.0 and s["observed_pct"][0] >= 40.0
    _check_energy(s, sim, ref, cfg, turn_of_whole=0.01)


def test_two_target_mission_and_its_report(tmp_path):
    cfg = _cfg(2)
    s = fly(cfg, 2, TWO_TARGET_SPEEDUP, tmp_path)
    ref = _reference(cfg, 2)
    _common_checks(s, cfg)
    assert s["all_observed"] and s["error_m_mean"] < 40.0
    assert min(s["observed_pct"]) >= 15.0
    _check_energy(s, json.loads((tmp_path / "sim.json").read_text()), ref, cfg,
                  turn_of_whole=0.025)
    # the report: summary, plot, a tlog with both directions in it
    assert json.loads((tmp_path / "summary.json").read_text())["plans"] == s["plans"]
    png = plot(tmp_path)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    types = {m.get_type() for _, m in read_tlog(tmp_path / "daemon.tlog")}
    assert {"ATTITUDE", "DETECTION_FRAME", "DETECTION", "SET_ATTITUDE_TARGET", "HEARTBEAT",
            "BATTERY_STATUS", "COMMAND_ACK", "COMMAND_LONG"} <= types


def test_guidance_sitl_command_json_and_pymavlink_reads_the_tlog(tmp_path, capsys,
                                                                 monkeypatch):
    """``guidance.sitl.main`` here, its sim and daemon as processes (``python -m guidance``
    as a process is the next test's)."""
    monkeypatch.setenv("MAVLINK20", "1")                 # main sets it; keep it to this test
    report = tmp_path / "report"
    code = sitl.main(["--duration", "24", "--speedup", "20", "--seed", "3", "--report",
                      str(report), "--json"])
    res = capsys.readouterr()
    assert code == 0, res.err[-2000:]
    out = json.loads(res.out.strip().splitlines()[-1])
    assert set(SPEC_KEYS) <= set(out)
    assert out["duration_s"] == 24.0 and out["speedup"] == 20.0 and out["plans"] == 6
    assert isinstance(out["observed_pct"], list) and len(out["observed_pct"]) == 1
    for name in ("summary.json", "trajectory.png", "daemon.tlog", "sim.json", "daemon.json"):
        assert (report / name).stat().st_size > 0, name
    dump = subprocess.run(
        [sys.executable, "-c", "import sys\nfrom pymavlink import mavutil\n"
         "m = mavutil.mavlink_connection(sys.argv[1], dialect='common')\nn = {}\n"
         "while (msg := m.recv_match(blocking=False)) is not None:\n"
         "    n[msg.get_type()] = n.get(msg.get_type(), 0) + 1\nprint(n)",
         str(report / "daemon.tlog")], capture_output=True, text=True, timeout=60, env=env())
    assert "SET_ATTITUDE_TARGET" in dump.stdout and "ATTITUDE" in dump.stdout, dump.stderr


@pytest.mark.parametrize("args,needle", [
    (["--speedup", "-1"], "--speedup"),
    (["--seed", "x"], "--seed"),
    (["--scenario", "{cfg}"], "planner.horizon"),
])
def test_bad_input_is_one_line_and_exit_2(tmp_path, args, needle, capsys, monkeypatch):
    monkeypatch.setenv("MAVLINK20", "1")                 # main sets it; keep it to this test
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "bad.yaml"
    bad.write_text("planner:\n  horizon: 6\n")
    args = [a.format(cfg=bad) for a in args]
    assert sitl.main(args) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and needle in err


def test_the_guidance_command_runs_sitl_and_the_daemon_form(tmp_path, capsys, monkeypatch):
    """``guidance sitl`` and ``guidance --mavlink URL ...`` go through ``guidance.cli``: the
    console process for a mission and for a refusal (exit 2, one line), ``guidance.cli.main``
    here for the other refusals (each process costs an interpreter's start)."""
    report = tmp_path / "r"
    res = subprocess.run([sys.executable, "-m", "guidance", "sitl", "--duration", "12",
                          "--speedup", "20", "--report", str(report), "--json"],
                         capture_output=True, text=True, timeout=120, env=env(), cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert set(SPEC_KEYS) <= set(out) and out["plans"] == 3 and out["speedup"] == 20.0
    res = subprocess.run([sys.executable, "-m", "guidance", "--mavlink", "udp:127.0.0.1:9",
                          "--cue", str(tmp_path / "none")], capture_output=True, text=True,
                         timeout=60, env=env(), cwd=tmp_path)
    assert res.returncode == 2 and "cannot read" in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1, res.stderr
    monkeypatch.setenv("MAVLINK20", "1")                 # main sets it; keep it to this test
    for args, needle in ((["sitl", "--speedup", "-1"], "--speedup"),
                         (["--mavlink", "udp:127.0.0.1:9", "--autopilot", "apm"], "--autopilot")):
        assert cli.main(args) == 2
        err = capsys.readouterr().err
        assert needle in err and len(err.strip().splitlines()) == 1, err
