"""MAVProxy, as it comes (``mavproxy`` of the test extras), on sim-vehicle's ``--out`` with the
guidance daemon on the primary link: the ground station that works out of the box (issue 13).

The station connects first: it sees the vehicle waiting (GUIDED, disarmed, the clock at 0, a
STATUSTEXT saying what it waits for) and reads the parameters, by MAVLink FTP first (refused
at once: the sim has no files) and then the parameter list, without a retry or a timeout. The
daemon then starts the clock: MAVProxy sees the vehicle arm and the daemon's component (191)
through the sim's routing, and prints no alarm at all.
"""

from __future__ import annotations

import pytest
from mavproxy_support import MavProxy
from sitl_support import LOCALHOST, start_daemon, start_sim, wait_until, write_config, write_cue

from bridge.link import free_udp_port, read_tlog
from guidance.config import config_from_dict

pytestmark = pytest.mark.scenario       # MAVProxy is in the test extras: missing, these fail

SEED = 0
MAV_CMD_DO_SET_ROI_LOCATION, MAV_CMD_DO_SET_ROI_NONE = 195, 197


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    """sim-vehicle (its clock waiting for the daemon), MAVProxy on its --out, then the daemon;
    yields (sim, mavproxy, its lines before the daemon, the scratch dir) once MAVProxy has
    seen the vehicle armed and the daemon's component; stops all three at the end."""
    tmp = tmp_path_factory.mktemp("mavproxy")
    cfg = config_from_dict({"scenario": {"duration_s": 400.0}})
    cfg_path = write_config(tmp, cfg)
    p_daemon, p_gcs = free_udp_port(), free_udp_port()
    sim = start_sim(tmp, cfg_path, f"udpout:{LOCALHOST}:{p_daemon}", seed=SEED,
                    speedup=4.0, duration_s=400.0, outs=(f"udpout:{LOCALHOST}:{p_gcs}",))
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
        yield sim, gcs, waiting, tmp
    finally:
        for p in reversed(procs):
            p.stop()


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
