"""Faults around the daemon, in process: the sim vehicle's server and the daemon on a seeded
loopback net with a fake wall clock (``tests/loopback_sitl.py``), so every run is the same run
however loaded the machine.

- a flood of garbage, bad CRCs, truncated frames, other system ids and NaN / out-of-range fields
  into the daemon's link: counted, ignored, the mission flies exactly as a clean one does;
- valid frames dropped, late (vehicle seconds), duplicated, reordered and corrupted both ways:
  every plan on time, nothing mistaken for a reboot, the mission flown as a clean one is;
- the sim paused (2.5 s of wall time): the daemon stops commanding after 1.5 s of wall time,
  says so, and resumes when telemetry returns;
- the daemon killed mid-flight: the sim loiters after its 3 s attitude timeout and flies on
  with a new daemon;
- vehicle time jumping back (the vehicle rebooted): the daemon restarts its tracker.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import measured_mission, read_tlog, turning_energy_wh

from bridge.dialect import fovtrack
from bridge.loopback import Faults
from guidance.config import with_overrides
from guidance.mission import run_mission
from guidance.sitl import summarise

HANDOVER_EVENTS = ("waiting", "asking", "in_control", "pilot")   # guidance.handover's states
pytestmark = pytest.mark.scenario

LOITER_BANK_RAD = math.radians(20.0)
SPEEDUP = 20.0


def _cfg(duration_s, n_targets=1):
    # publish off: the map messages (tests/test_operator.py) are more frames on the faulted
    # wire, and would move which frames each seeded fault hits; these runs keep the wire
    # their figures were measured on
    return with_overrides(measured_mission(), {"scenario.duration_s": duration_s,
                                             "scenario.n_targets": n_targets,
                                             "publish.enabled": False})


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


def _mission(cfg, seed=0, **kw) -> tuple[dict, dict, LoopbackSitl]:
    with LoopbackSitl(cfg, seed, speedup=SPEEDUP, **kw) as rig:
        rig.fly()
    return rig.sim_record(), rig.daemon_record(), rig


def _check_flown_like_run_mission(s: dict, sim: dict, cfg, seed: int, turn_rel: float) -> None:
    """Energy as run_mission's with the same seed and physics step, within 6 %, and the part
    spent turning (above straight-and-level flight at the speeds flown, about 8 % of it: within
    6 % a straight-and-level flight would pass) within ``turn_rel``."""
    ref = run_mission(with_overrides(cfg, {"sim.physics_dt_s": 0.02}), seed, record=True)
    assert s["energy_wh"] == pytest.approx(ref.energy_wh, rel=0.06)
    step = cfg.planner.step_s
    turn_ref = turning_energy_wh(ref.energy_wh, ref.history["uav"][:, 2], step)
    turn = turning_energy_wh(s["energy_wh"], [x["uav"][2] for x in sim["steps"]], step)
    assert turn_ref > 0.05 * ref.energy_wh                 # run_mission turns (~8 % here)
    assert turn == pytest.approx(turn_ref, rel=turn_rel)


@pytest.fixture(scope="module")
def clean_80s():
    """An 80 s mission with nothing wrong, the one the faulty runs are compared with."""
    sim, daemon, _ = _mission(_cfg(80.0))
    return sim, daemon


def test_flood_of_bad_traffic_is_counted_and_changes_nothing(clean_80s):
    cfg = _cfg(80.0)
    dgrams = _bad_datagrams(np.random.default_rng(5))
    sent, next_wall = [0], [0.0]

    def flood(rig):                 # into the daemon's link, 10 every 4 ms of wall time
        while rig.wall() >= next_wall[0]:
            for d in dgrams:
                rig.daemon_link.inbox.put(d)
            sent[0] += len(dgrams)
            next_wall[0] = max(next_wall[0], rig.wall()) + 0.004

    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        rig.each_wait.append(flood)
        rig.fly()
    sim, daemon = rig.sim_record(), rig.daemon_record()
    d = daemon["summary"]
    link = d["link"]
    assert sent[0] > 5000
    assert link["bad_data"] > 500 and link["truncated"] > 500 and link["foreign_system"] > 500
    for mtype in ("ATTITUDE", "LOCAL_POSITION_NED", "DETECTION", "BATTERY_STATUS"):
        assert d["rejected_fields"][mtype] > 100, mtype
    assert d["clock"]["reboots"] == 0 and d["tracker_restarts"] == 0
    s = summarise(sim, daemon, SPEEDUP)
    assert s["plans"] == 20 and s["stale_events"] == 0 and s["frames_tracked"] == 40
    assert s["all_observed"] and s["error_m_mean"] < 20.0
    _check_flown_like_run_mission(s, sim, cfg, 0, turn_rel=0.1)
    assert "rejected ATTITUDE" in rig.text("guidance")
    # changes nothing: the same plans, commands and flight as without the flood
    clean_sim, clean_daemon = clean_80s
    assert daemon["plans"] == clean_daemon["plans"] and daemon["flight"] == clean_daemon["flight"]
    assert sim["steps"] == clean_sim["steps"]
    assert sim["summary"]["energy_wh"] == clean_sim["summary"]["energy_wh"]


DOWN = Faults(drop=0.05, duplicate=0.05, reorder=0.05, corrupt=0.01, delay_s=0.1, jitter_s=0.05)
UP = Faults(drop=0.1, duplicate=0.05, reorder=0.05, corrupt=0.01, delay_s=0.1, jitter_s=0.05)


def test_lost_late_duplicated_reordered_frames_both_ways(clean_80s):
    cfg = _cfg(80.0)
    sim, daemon, rig = _mission(cfg, to_daemon=DOWN, to_vehicle=UP, fault_seed=3)
    d, v = daemon["summary"], sim["summary"]
    down, up = rig.daemon_link.inbox.counters, rig.vehicle_links[0].inbox.counters
    # the faults happened, at about their rates (5 sd of a binomial)
    for w, f in ((down, DOWN), (up, UP)):
        for k, p in ((w.dropped, f.drop), (w.duplicated, f.duplicate),
                     (w.corrupted, f.corrupt)):
            assert abs(k - w.put * p) <= 5 * math.sqrt(w.put * p * (1 - p)) + 1, (k, w.put, p)
        assert w.reordered > 0.5 * w.put * f.reorder
    # the daemon saw them for what they are: reordering is not a reboot, a corrupted frame
    # is bad data, a duplicated detection is a duplicate, nothing went stale
    assert d["clock"]["reboots"] == 0 and d["clock"]["reordered"] > 20
    assert d["tracker_restarts"] == 0 and d["reboots"] == 0 and d["stale_events"] == 0
    assert d["link"]["bad_data"] + d["link"]["unknown_id"] + d["link"]["truncated"] \
        == down.corrupted
    assert d["assembler"]["duplicates"] > 0 and not d["rejected_fields"]
    # every plan on its instant, and most frames in spite of the losses
    s = summarise(sim, daemon, SPEEDUP)
    assert s["plans"] == 20 and s["skipped_plans"] == 0
    assert [p["t_s"] for p in daemon["plans"]] == [p["t_s"] for p in clean_80s[1]["plans"]]
    assert 32 <= s["frames_tracked"] < 40
    # the vehicle: a tenth of the commands lost never leaves it 3 s without a target
    assert v["loiter_entries"] == 0
    assert v["targets_accepted"] == pytest.approx(
        d["commands_sent"] * (1 - UP.drop - UP.corrupt) * (1 + UP.duplicate), rel=0.05)
    assert s["all_observed"] and s["error_m_mean"] < 20.0
    # a different flight (fewer frames, later states: 16 % less turning with this seed), but
    # a turning one
    _check_flown_like_run_mission(s, sim, cfg, 0, turn_rel=0.25)


def test_the_same_fault_seed_gives_the_same_run():
    cfg = _cfg(16.0)
    runs = [_mission(cfg, to_daemon=DOWN, to_vehicle=UP, fault_seed=seed)[:2]
            for seed in (8, 8, 9)]
    (sim_a, d_a), (sim_b, d_b), (sim_c, d_c) = runs
    assert d_a["plans"] == d_b["plans"] and d_a["flight"] == d_b["flight"]
    assert sim_a["steps"] == sim_b["steps"] and d_a["summary"] == d_b["summary"]
    assert d_a["summary"]["link"] != d_c["summary"]["link"]       # another seed, other faults


def test_sim_paused_daemon_stops_commanding_and_resumes(tmp_path):
    cfg = _cfg(40.0)
    with LoopbackSitl(cfg, 0, speedup=10.0, tlog=tmp_path / "daemon.tlog") as rig:
        rig.at(10.0, rig.pause(2.5))                          # SIGSTOP, 2.5 s, SIGCONT
        rig.fly()
    rec = rig.daemon_record()
    d, events = rec["summary"], rig.events
    assert d["stale_events"] == 1
    events = [(w, e) for w, e in events if e["event"] not in HANDOVER_EVENTS]
    assert [e["event"] for _, e in events] == ["telemetry lost", "telemetry back"]
    lost, back = events[0][0], events[1][0]
    assert 0.7 <= back - lost <= 3.0                        # 2.5 s pause less the 1.5 s wait
    commands = [u for u, m in read_tlog(tmp_path / "daemon.tlog")
                if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert not [u for u in commands if lost < u < back - 0.01]     # silent while stale
    assert any(u > back for u in commands)                           # and back after
    text = rig.text("guidance")
    assert "stopped commanding" in text and "commanding again" in text
    s = rig.sim_record()["summary"]
    assert s["loiter_entries"] == 0                          # vehicle time stood still too
    assert s["stalls"] >= 1 and s["t_s"] == pytest.approx(40.0)
    assert d["plans"] == 10 and d["skipped_plans"] == 0


def test_daemon_killed_sim_loiters_then_flies_on_with_a_new_daemon():
    cfg = _cfg(45.0)
    t = {}

    def kill(rig):
        t["kill"] = rig.vehicle_t_s
        rig.kill_daemon()

    def restart(rig):
        t["restart"] = rig.vehicle_t_s
        t["second"] = rig.start_daemon()

    with LoopbackSitl(cfg, 0, speedup=5.0, watch=True) as rig:
        rig.at(8.0, kill)
        rig.at(13.0, restart)                                  # t_kill + 5 s
        rig.fly()
    t_kill = t["kill"]
    assert t_kill == pytest.approx(8.0) and t["restart"] == pytest.approx(t_kill + 5.0)
    rolls = lambda t0, t1: [r for ts, r in rig.attitudes if t0 <= ts <= t1]  # noqa: E731
    loiter = rolls(t_kill + 3.3, t_kill + 5.0)
    assert loiter and all(r == pytest.approx(LOITER_BANK_RAD, abs=1e-6) for r in loiter)
    back = [line.t_s for line in rig.log if line.logger == "sim-vehicle"
            and "attitude targets again" in line.text]
    assert len(back) == 1 and back[0] > t["restart"]
    t_back = back[0]
    after = rolls(t_back + 0.5, t_back + 4.0)
    assert any(abs(r - LOITER_BANK_RAD) > 1e-3 for r in after)   # flying the new plans
    s = rig.sim_record()["summary"]
    assert s["loiter_entries"] == 1 and s["t_s"] == pytest.approx(45.0)
    assert "no attitude target for 3 s" in rig.text("sim-vehicle")
    d2 = t["second"].summary()
    assert d2["plans"] >= 2 and d2["commands_sent"] > 20


def test_vehicle_time_jumping_back_restarts_the_tracker():
    cfg = _cfg(20.0)
    with LoopbackSitl(cfg, 0, speedup=10.0) as rig:
        rig.fly(20.0)
        rig.idle(3.0)                        # the first sim gone, the second not yet up
        rig.fly(20.0)                        # boots at t = 0
    rec = rig.daemon_record()
    d = rec["summary"]
    assert d["clock"]["reboots"] == 1 and d["tracker_restarts"] == 1 and d["reboots"] == 1
    assert [e["event"] for e in rec["events"] if e["event"] not in HANDOVER_EVENTS] == [
        "telemetry lost", "telemetry back", "reboot"]
    assert "rebooted" in rig.text("guidance")
    boots = [s["boot_s"] for s in rec["samples"]]
    restart = next(i for i in range(1, len(boots)) if boots[i] < boots[i - 1])
    assert boots[restart] == 0.0                              # the schedule starts over
    assert d["plans"] == 10                                   # five per boot
    plan_t = [p["t_s"] for p in rec["plans"]]
    assert plan_t == sorted(plan_t)                           # the timeline never goes back
