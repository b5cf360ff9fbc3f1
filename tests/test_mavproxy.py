"""MAVProxy, as it comes (``mavproxy`` of the test extras), on sim-vehicle's ``--out`` with the
guidance daemon on the primary link: the ground station that works out of the box (issue 13).

The station connects first: it sees the vehicle waiting (GUIDED, disarmed, the clock at 0, a
STATUSTEXT saying what it waits for) and reads the parameters, by MAVLink FTP first (refused
at once: the sim has no files) and then the parameter list, without a retry or a timeout. The
daemon then starts the clock: MAVProxy sees the vehicle arm and the daemon's component (191)
through the sim's routing, and prints no alarm at all.
"""

from __future__ import annotations

import contextlib
import re

import pytest
from mavproxy_support import ALARMS, MavProxy
from sitl_support import LOCALHOST, start_daemon, start_sim, wait_until, write_config, write_cue

from bridge.link import free_udp_port, read_tlog
from guidance.config import config_from_dict

pytestmark = pytest.mark.scenario       # MAVProxy is in the test extras: missing, these fail

SEED = 0
MAV_CMD_DO_SET_ROI_LOCATION, MAV_CMD_DO_SET_ROI_NONE = 195, 197


@contextlib.contextmanager
def mavproxy_flight(tmp, cfg, speedup: float):
    """sim-vehicle (its clock waiting for the daemon), MAVProxy on its --out, then the daemon;
    yields (sim, mavproxy, its lines before the daemon) once MAVProxy has seen the vehicle
    armed and the daemon's component; stops all three at the end."""
    cfg_path = write_config(tmp, cfg)
    p_daemon, p_gcs = free_udp_port(), free_udp_port()
    sim = start_sim(tmp, cfg_path, f"udpout:{LOCALHOST}:{p_daemon}", seed=SEED,
                    speedup=speedup, duration_s=cfg.scenario.duration_s,
                    outs=(f"udpout:{LOCALHOST}:{p_gcs}",))
    procs = [sim]
    try:
        wait_until(lambda: "waiting for" in sim.text(), 30.0, "sim-vehicle up")
        gcs = MavProxy.start(tmp, p_gcs)
        procs.append(gcs)
        gcs.wait_for(r"Received \d+ parameters")
        waiting = gcs.lines()
        procs.append(start_daemon(tmp, cfg_path, f"udpin:{LOCALHOST}:{p_daemon}",
                                  cue=write_cue(tmp, cfg, SEED)))
        gcs.wait_for(r"\bARMED")
        gcs.wait_for(r"Detected vehicle 1:191")
        yield sim, gcs, waiting
    finally:
        for p in reversed(procs):
            p.stop()


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """(sim, mavproxy, its lines before the daemon, the scratch dir) of a 400 s mission at
    4x, for the tests below to look at while it flies."""
    tmp = tmp_path_factory.mktemp("mavproxy")
    with mavproxy_flight(tmp, config_from_dict({"scenario": {"duration_s": 400.0}}), 4.0) as f:
        yield (*f, tmp)


def from_daemon(gcs: MavProxy, types) -> list:
    return [m for m in gcs.messages(types) if (m.get_srcSystem(), m.get_srcComponent()) == (1, 191)]


def test_mavproxy_sees_the_vehicle_waiting_then_flying_and_prints_no_alarm(flight):
    sim, gcs, waiting, _ = flight
    gcs.send("param show GUIDED_TIMEOUT")
    gcs.wait_for(r"GUIDED_TIMEOUT\s+3\.0")
    text = "\n".join(gcs.lines())
    # before the daemon: the vehicle in GUIDED, not armed, saying why it waits
    before = "\n".join(waiting)
    assert "Detected vehicle 1:1 on link 0" in before and "Mode GUIDED" in before
    assert "Received 8 parameters" in before and "ARMED" not in before
    assert "AP: Clock waits for an onboard controller's heartbeat" in text
    # then: armed, and the daemon heard through the sim
    assert "ARMED" in text and "Detected vehicle 1:191 on link 0" in text
    assert gcs.alarms() == [], "\n".join(gcs.alarms())
    # its tlog: the daemon's heartbeats, the clock at 0 while waiting and moving after
    wait_until(lambda: from_daemon(gcs, ["HEARTBEAT"]), 5.0, "the daemon's heartbeat logged")
    hb = {(m.get_srcSystem(), m.get_srcComponent(), m.type) for m in gcs.messages(["HEARTBEAT"])}
    assert (1, 191, 18) in hb and (1, 1, 1) in hb           # ONBOARD_CONTROLLER, FIXED_WING
    boot_ms = [m.time_boot_ms for m in gcs.messages(["ATTITUDE"]) if m.get_srcComponent() == 1]
    assert boot_ms[0] == 0 and boot_ms[-1] > 0
    ftp = [m for m in gcs.messages(["FILE_TRANSFER_PROTOCOL"]) if m.get_srcSystem() == 1]
    assert ftp and all(m.payload[3] in (128, 129) for m in ftp)     # answered: ACK or NAK
    assert "heard system 1 component 191" in sim.text()


def _send_to_daemon(gcs: MavProxy, command: str) -> None:
    gcs.send("set target_component 191")
    gcs.send(command)
    gcs.send("set target_component 1")


def test_a_command_for_the_daemon_reaches_it_and_the_vehicle_does_not_answer(flight):
    """MAVProxy's COMMAND_LONG to component 191 is routed to the daemon alone; sim-vehicle
    never acknowledges it itself."""
    sim, gcs, _, tmp = flight
    _send_to_daemon(gcs, "long DO_SET_ROI_NONE 0")
    wait_until(lambda: any(m.command == MAV_CMD_DO_SET_ROI_NONE for _, m in
                           read_tlog(tmp / "daemon.tlog", ["COMMAND_LONG"])), 10.0,
               "the command in the daemon's tlog")
    sent = [m for m in gcs.messages(["COMMAND_LONG"]) if m.command == MAV_CMD_DO_SET_ROI_NONE]
    assert [(m.target_system, m.target_component) for m in sent] == [(1, 191)]
    routed = [m for _, m in read_tlog(tmp / "daemon.tlog", ["COMMAND_LONG"])
              if m.command == MAV_CMD_DO_SET_ROI_NONE]
    assert [(m.get_srcSystem(), m.get_srcComponent()) for m in routed] == [(255, 230)]
    acks = [m for m in gcs.messages(["COMMAND_ACK"]) if m.command == MAV_CMD_DO_SET_ROI_NONE]
    assert all(m.get_srcComponent() == 191 for m in acks), acks   # the daemon's, if any


def test_roi_commands_to_the_daemon_are_acknowledged(flight):
    sim, gcs, _, _ = flight
    _send_to_daemon(gcs, "long DO_SET_ROI_LOCATION 0 0 0 0 39.0 -84.0 0")
    _send_to_daemon(gcs, "long DO_SET_ROI_NONE 0")
    wanted = {MAV_CMD_DO_SET_ROI_LOCATION, MAV_CMD_DO_SET_ROI_NONE}
    wait_until(lambda: wanted <= {m.command for m in from_daemon(gcs, ["COMMAND_ACK"])},
               8.0, "the daemon's COMMAND_ACKs")
    for m in from_daemon(gcs, ["COMMAND_ACK"]):
        if m.command in wanted:
            assert m.result == 0 and (m.target_system, m.target_component) == (255, 230)


def test_the_daemons_tracks_reach_mavproxy_and_parse(flight):
    """Both map messages, as MAVProxy's own parser logged them: the primary track and one
    ADSB_VEHICLE labelled TRK1, near the origin where the scenario's target is."""
    sim, gcs, _, _ = flight
    types = ["CAMERA_TRACKING_GEO_STATUS", "ADSB_VEHICLE"]
    wait_until(lambda: {m.get_type() for m in from_daemon(gcs, types)} == set(types), 8.0,
               "both map messages from the daemon")
    got = from_daemon(gcs, types)
    for m in got:
        lat, lon = (m.lat, m.lon)
        assert abs(lat * 1e-7 - 39.0) < 0.1 and abs(lon * 1e-7 + 84.0) < 0.1
    assert {m.callsign for m in got if m.get_type() == "ADSB_VEHICLE"} <= {"TRK1", "TRK1LOST"}


@pytest.mark.slow
def test_a_400_s_mission_on_mavproxy_s_map(tmp_path):
    """Issue 13's measure: MAVProxy on sim-vehicle's --out for a whole 400 s mission. Each
    map message is read back from MAVProxy's own tlog with its parser (stock pymavlink's
    ardupilotmega dialect, which MAVProxy loads), placed in vehicle time by
    the ATTITUDE before it in that log, and held against the sim's truth."""
    import math

    import numpy as np
    from pymavlink import mavutil

    from bridge.fields import GeoOrigin
    cfg = config_from_dict({"scenario": {"duration_s": 400.0}})
    with mavproxy_flight(tmp_path, cfg, 10.0) as (sim, gcs, _):
        assert sim.wait(120.0) == 0
    truth = sim.data()["steps"]
    o = GeoOrigin(cfg.origin.lat_deg, cfg.origin.lon_deg, cfg.origin.alt_amsl_m)
    t_s, geo, adsb, dist = None, [], [], []
    log = mavutil.mavlink_connection(str(gcs.tlog), dialect="ardupilotmega")  # as MAVProxy
    while (m := log.recv_match()) is not None:
        src = (m.get_srcSystem(), m.get_srcComponent())
        if src == (1, 1) and m.get_type() == "ATTITUDE":
            t_s = m.time_boot_ms * 1e-3
        elif src == (1, 191) and t_s is not None and m.get_type() in (
                "CAMERA_TRACKING_GEO_STATUS", "ADSB_VEHICLE"):
            (geo if m.get_type() == "CAMERA_TRACKING_GEO_STATUS" else adsb).append((t_s, m))
            if m.get_type() == "CAMERA_TRACKING_GEO_STATUS":
                n, e, _ = o.to_ned(m.lat * 1e-7, m.lon * 1e-7, m.alt)
                st = [s for s in truth if s["t_s"] <= t_s] or truth[:1]
                x = np.array(st[-1]["targets"][0])
                dt = t_s - st[-1]["t_s"]
                dist.append(math.hypot(n - x[0] - x[2] * dt, e - x[1] - x[3] * dt))
    span = geo[-1][0] - geo[0][0]
    lines = gcs.lines()
    alarms = [ln for ln in lines if any(re.search(a, ln) for a in ALARMS)
              and not ln.startswith("Unloading module")]     # its own exit, after stop()
    print(f"\nissue 13, MAVProxy on --out for 400 s: {len(geo)} CAMERA_TRACKING_GEO_STATUS "
          f"({(len(geo) - 1) / span:.2f} Hz), {len(adsb)} ADSB_VEHICLE "
          f"({(len(adsb) - 1) / span:.2f} Hz); primary track against the truth: median "
          f"{np.median(dist):.1f} m, p90 {np.percentile(dist, 90):.1f} m; {len(lines)} lines "
          f"of MAVProxy output, {len(alarms)} alarm lines")
    (tmp_path.parent / "mavproxy_session.txt").write_text("\n".join(lines))
    assert not alarms, alarms
    assert span > 350.0 and (len(geo) - 1) / span == pytest.approx(1.0, rel=0.1)
    assert (len(adsb) - 1) / span == pytest.approx(1.0, rel=0.1)
    assert {m.callsign for _, m in adsb} <= {"TRK1", "TRK1LOST"}
    assert np.median(dist) < 10.0 and np.percentile(dist, 90) < 30.0
