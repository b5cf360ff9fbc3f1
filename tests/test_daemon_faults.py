"""Faults around the daemon, each over loopback with the real processes.

- a flood of garbage, bad CRCs, truncated frames, other system ids and NaN / out-of-range fields
  into the daemon's port: counted, ignored, the mission flies as a clean one does;
- the sim paused (SIGSTOP): the daemon stops commanding after 1.5 s of wall time, says so, and
  resumes when telemetry returns;
- the daemon killed mid-flight: the sim loiters after its 3 s attitude timeout and flies on
  with a new daemon;
- vehicle time jumping back (the vehicle rebooted): the daemon restarts its tracker.
"""

from __future__ import annotations

import math
import socket
import time

import numpy as np
import pytest
from sitl_support import (
    LOCALHOST,
    Watcher,
    fly_while,
    read_tlog,
    start_daemon,
    start_sim,
    wait_until,
    write_config,
    write_cue,
)

from bridge.dialect import fovtrack
from bridge.link import free_udp_port
from guidance.config import with_overrides
from guidance.mission import run_mission
from guidance.sitl import default_config, summarise

HANDOVER_EVENTS = ("waiting", "asking", "in_control", "pilot")   # guidance.handover's states
pytestmark = pytest.mark.scenario

LOITER_BANK_RAD = math.radians(20.0)


def _setup(tmp_path, duration_s, n_targets=1, seed=0):
    cfg = with_overrides(default_config(), {"scenario.duration_s": duration_s,
                                            "scenario.n_targets": n_targets})
    return cfg, write_config(tmp_path, cfg), write_cue(tmp_path, cfg, seed)


def _pack(msg, sysid=1, compid=1) -> bytes:
    return bytes(msg.pack(fovtrack.MAVLink(None, srcSystem=sysid, srcComponent=compid)))


def _bad_datagrams(rng) -> list[bytes]:
    """One of each fault: garbage, bad CRC, cut frames, other systems, NaN / out-of-range."""
    nan = float("nan")
    good = _pack(fovtrack.MAVLink_heartbeat_message(1, 3, 0, 15, 4, 3))
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0x5A
    att_nan = fovtrack.MAVLink_attitude_message(1000, nan, 0.0, 0.0, 0.0, 0.0, 0.0)
    return [
        rng.bytes(64), bytes(bad_crc), good[:-5], good[:4],
        _pack(fovtrack.MAVLink_attitude_message(999_000, 0.5, 0, 1.0, 0, 0, 0), sysid=42),
        _pack(fovtrack.MAVLink_heartbeat_message(1, 3, 0, 15, 4, 3), sysid=42),
        _pack(att_nan),                                                       # NaN roll
        _pack(fovtrack.MAVLink_local_position_ned_message(1000, 1e9, 0, 0, 0, 0, 0)),
        _pack(fovtrack.MAVLink_detection_message(1_000_000, 7, 0, 10.0, 10.0, -4.0, 0.0,
                                                 4.0, 1.0), compid=100),     # cov < 0
        _pack(fovtrack.MAVLink_battery_status_message(0, 0, 0, 0, [65535] * 10, -1, -1, -9,
                                                      50)),                  # energy < -1
    ]


def test_flood_of_bad_traffic_is_counted_and_changes_nothing(tmp_path):
    cfg, cfg_path, cue = _setup(tmp_path, 80.0)
    port = free_udp_port()
    daemon = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue)
    sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=20.0,
                    duration_s=80.0)
    sent = [0]

    def flood(stop):
        rng = np.random.default_rng(5)
        dgrams = _bad_datagrams(rng)
        end = time.monotonic() + 60.0                        # bounded even if the test hangs
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set() and time.monotonic() < end:
                for d in dgrams:
                    s.sendto(d, (LOCALHOST, port))
                sent[0] += len(dgrams)
                time.sleep(0.004)                           # ~2500 datagrams a second

    fly_while(sim, daemon, flood)
    d = daemon.data()["summary"]
    link = d["link"]
    assert sent[0] > 5000
    assert link["bad_data"] > 500 and link["truncated"] > 500 and link["foreign_system"] > 500
    for mtype in ("ATTITUDE", "LOCAL_POSITION_NED", "DETECTION", "BATTERY_STATUS"):
        assert d["rejected_fields"][mtype] > 100, mtype
    assert d["clock"]["reboots"] == 0 and d["tracker_restarts"] == 0
    s = summarise(sim.data(), daemon.data(), 20.0)
    ref = run_mission(with_overrides(cfg, {"sim.physics_dt_s": 0.02}), 0)
    assert s["plans"] == 20 and s["stale_events"] == 0 and s["frames_tracked"] == 40
    assert s["all_observed"] and s["error_m_mean"] < 20.0
    assert s["energy_wh"] == pytest.approx(ref.energy_wh, rel=0.06)
    assert "rejected ATTITUDE" in daemon.text()


def test_sim_paused_daemon_stops_commanding_and_resumes(tmp_path):
    cfg, cfg_path, cue = _setup(tmp_path, 40.0)
    port = free_udp_port()
    daemon = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue)
    sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=10.0,
                    duration_s=40.0)
    try:
        wait_until(lambda: "mission clock starts" in daemon.text(), 30.0, "daemon hears the sim")
        time.sleep(1.0)                                       # ~10 s of vehicle time
        sim.pause()
        time.sleep(2.5)
        sim.resume()
        sim.wait(60.0)
    finally:
        sim.resume()
        sim.kill()
        daemon.stop()
    rec = daemon.data()
    d, events = rec["summary"], rec["events"]
    assert d["stale_events"] == 1
    events = [e for e in events if e["event"] not in HANDOVER_EVENTS]
    assert [e["event"] for e in events] == ["telemetry lost", "telemetry back"]
    lost, back = events[0]["unix_s"], events[1]["unix_s"]
    assert 0.7 <= back - lost <= 3.0                        # 2.5 s pause less the 1.5 s wait
    commands = [u for u, m in read_tlog(tmp_path / "daemon.tlog")
                if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert not [u for u in commands if lost < u < back - 0.01]     # silent while stale
    assert any(u > back for u in commands)                           # and back after
    assert "stopped commanding" in daemon.text() and "commanding again" in daemon.text()
    s = sim.data()["summary"]
    assert s["loiter_entries"] == 0                          # vehicle time stood still too
    assert s["stalls"] >= 1 and s["t_s"] == pytest.approx(40.0)
    assert d["plans"] == 10 and d["skipped_plans"] == 0


def test_daemon_killed_sim_loiters_then_flies_on_with_a_new_daemon(tmp_path):
    cfg, cfg_path, cue = _setup(tmp_path, 45.0)
    port = free_udp_port()
    watcher, wport = Watcher.listen()
    daemon = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue)
    sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=5.0,
                    duration_s=45.0, outs=(f"udpout:{LOCALHOST}:{wport}",))
    second = None
    try:
        watcher.until_vehicle_time(8.0, backstop_s=40.0)
        daemon.kill()
        t_kill = watcher.t_s
        watcher.until_vehicle_time(t_kill + 5.0)
        loiter = watcher.rolls_between(t_kill + 3.3, t_kill + 5.0)
        assert loiter and all(r == pytest.approx(LOITER_BANK_RAD, abs=1e-6) for r in loiter)
        second = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue,
                              name="daemon2")
        watcher.until(lambda: "attitude targets again" in sim.text(), 30.0, "commands return")
        t_back = watcher.t_s
        watcher.until_vehicle_time(t_back + 4.0)
        after = watcher.rolls_between(t_back + 0.5, t_back + 4.0)
        assert any(abs(r - LOITER_BANK_RAD) > 1e-3 for r in after)   # flying the new plans
        sim.wait(60.0)
    finally:
        watcher.close()
        sim.kill()
        daemon.kill()
        if second is not None:
            second.stop()
    s = sim.data()["summary"]
    assert s["loiter_entries"] == 1 and s["t_s"] == pytest.approx(45.0)
    assert "no attitude target for 3 s" in sim.text()
    d2 = second.data()["summary"]
    assert d2["plans"] >= 2 and d2["commands_sent"] > 20


def test_vehicle_time_jumping_back_restarts_the_tracker(tmp_path):
    cfg, cfg_path, cue = _setup(tmp_path, 20.0)
    port = free_udp_port()
    daemon = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue)
    try:
        for name in ("sim", "sim2"):                          # the second boots at t = 0
            sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=10.0,
                            duration_s=20.0, name=name)
            sim.wait(60.0)
    finally:
        daemon.stop()
    rec = daemon.data()
    d = rec["summary"]
    assert d["clock"]["reboots"] == 1 and d["tracker_restarts"] == 1 and d["reboots"] == 1
    assert [e["event"] for e in rec["events"] if e["event"] not in HANDOVER_EVENTS] == [
        "telemetry lost", "telemetry back", "reboot"]
    assert "rebooted" in daemon.text()
    boots = [s["boot_s"] for s in rec["samples"]]
    restart = next(i for i in range(1, len(boots)) if boots[i] < boots[i - 1])
    assert boots[restart] == 0.0                              # the schedule starts over
    assert d["plans"] == 10                                   # five per boot
    plan_t = [p["t_s"] for p in rec["plans"]]
    assert plan_t == sorted(plan_t)                           # the timeline never goes back
