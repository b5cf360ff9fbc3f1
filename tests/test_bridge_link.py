"""bridge.link over loopback UDP on ephemeral ports: exchange, deadlines, faults, signing.

Every wait is bounded by a wall-clock backstop that raises ``WaitTimeout``.
"""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from bridge import codec, detections
from bridge.dialect import fovtrack
from bridge.link import Link, free_udp_port
from bridge.signing import Signing, key_from_passphrase, wall_timestamp
from guidance.models.camera import footprint_corners_ned_m
from guidance.tracker.tracker import Frame

pytestmark = pytest.mark.scenario

LOCALHOST = "127.0.0.1"
KEY = key_from_passphrase("fovtrack test key")
WRONG_KEY = key_from_passphrase("not the key")


class WaitTimeout(AssertionError):
    """A bounded wait ran out of wall time."""


def wait_for(link: Link, pred, timeout_s: float = 3.0):
    """The first message ``pred`` accepts, or WaitTimeout after ``timeout_s`` of wall time."""
    backstop = time.monotonic() + timeout_s
    while (now := time.monotonic()) < backstop:
        msg = link.recv(min(now + 0.1, backstop))
        if msg is not None and pred(msg):
            return msg
    raise WaitTimeout(f"no matching message within {timeout_s} s; counters {link.counters}")


def drain_until(link: Link, cond, timeout_s: float = 3.0) -> list:
    """Receive until ``cond()`` holds; the messages accepted meanwhile."""
    got, backstop = [], time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() >= backstop:
            raise WaitTimeout(f"condition not met within {timeout_s} s; counters {link.counters}")
        msg = link.recv(time.monotonic() + 0.05)
        if msg is not None:
            got.append(msg)
    return got


def is_type(name):
    return lambda m: m.get_type() == name


def vehicle_heartbeat():
    return codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING, codec.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                  codec.MAV_MODE_FLAG_SAFETY_ARMED, codec.ARDUPLANE_MODE_GUIDED)


def daemon_heartbeat():
    return codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER, codec.MAV_AUTOPILOT_INVALID,
                                  0, 0)


def frame_bytes(msg, sysid=1, compid=1, key: bytes | None = None, ahead_s: float = 0.0) -> bytes:
    """The frame a separate sender (own sequence numbers, optional signing key) would emit."""
    mav = fovtrack.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = wall_timestamp(time.time() + ahead_s)
    return bytes(msg.pack(mav))


@pytest.fixture
def raw():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield s
    s.close()


@pytest.fixture
def links():
    """Open links, closed at the end; ``links(url, **kw)`` makes one."""
    opened = []

    def make(url, **kw):
        link = Link(url, **kw)
        opened.append(link)
        return link

    yield make
    for link in opened:
        link.close()


@pytest.fixture
def pair(links):
    """(daemon listening as in the SPEC, vehicle sending to it, the daemon's port)."""
    port = free_udp_port()
    daemon = links(f"udpin:{LOCALHOST}:{port}", source_system=1, source_component=191,
                   target_system=1)
    vehicle = links(f"udpout:{LOCALHOST}:{port}", source_system=1, source_component=1)
    return daemon, vehicle, port


# ---- exchange -------------------------------------------------------------------------------
def test_heartbeats_both_ways_in_mavlink2(pair):
    env_before = os.environ.get("MAVLINK20")
    daemon, vehicle, _ = pair
    assert not daemon.peer_known                     # udpin cannot send before it hears
    vehicle.send(vehicle_heartbeat())
    hb = wait_for(daemon, is_type("HEARTBEAT"))
    assert (hb.get_srcSystem(), hb.get_srcComponent()) == (1, 1)
    assert hb.get_msgbuf()[0] == fovtrack.PROTOCOL_MARKER_V2
    assert codec.decode(hb).is_vehicle and daemon.peer_known
    daemon.send(daemon_heartbeat())
    back = wait_for(vehicle, is_type("HEARTBEAT"))
    assert back.get_srcComponent() == codec.MAV_COMP_ID_ONBOARD_COMPUTER
    assert back.get_msgbuf()[0] == fovtrack.PROTOCOL_MARKER_V2
    # mavutil's auto_mavlink_version never ran: no environment change, no dialect swap
    assert os.environ.get("MAVLINK20") == env_before
    assert isinstance(daemon._conn.mav, fovtrack.MAVLink)
    import pymavlink.dialects.v20 as v20
    assert not (Path(v20.__file__).parent / "fovtrack.py").exists()  # nothing generated


def test_detection_frames_over_the_link(pair, links, geo):
    daemon, _, port = pair
    camera = links(f"udpout:{LOCALHOST}:{port}", source_system=1,
                   source_component=codec.MAV_COMP_ID_CAMERA)
    fp = footprint_corners_ned_m(0.0, 0.0, 500.0, 0.2, 0.5, geo.tan_half_w, geo.tan_half_h)
    frames = [Frame(12.0, np.array([[10.0, 20.0], [-30.0, 5.0]]),
                    np.array([np.diag([25.0, 16.0]), np.diag([9.0, 9.0])]), fp),
              Frame(14.0, np.zeros((0, 2)), np.zeros((0, 2, 2)), fp)]   # looked, saw nothing
    for seq, f in enumerate(frames):
        for msg in detections.encode_frame(f, seq, 0.0, 0.0, 500.0, 0.2, 0.0, 0.5):
            assert camera.send(msg)
    asm, done = detections.FrameAssembler(), []
    backstop = time.monotonic() + 3.0
    while len(done) < 2:
        if time.monotonic() > backstop:
            raise WaitTimeout(f"frames not assembled; counters {daemon.counters}")
        msg = daemon.recv(time.monotonic() + 0.1)
        if msg is not None and msg.get_type() in ("DETECTION_FRAME", "DETECTION"):
            assert msg.get_srcComponent() == codec.MAV_COMP_ID_CAMERA
            out = asm.add(codec.decode(msg))
            if out is not None:
                done.append(out.to_tracker_frame())
    assert [f.t_s for f in done] == [12.0, 14.0]
    np.testing.assert_allclose(done[0].positions_ne_m, frames[0].positions_ne_m, rtol=1e-7)
    assert done[1].positions_ne_m.shape == (0, 2)


# ---- deadlines ------------------------------------------------------------------------------
def test_recv_returns_none_at_the_deadline(pair):
    daemon, _, _ = pair
    t0 = time.monotonic()
    assert daemon.recv(t0 + 0.2) is None
    assert 0.2 <= time.monotonic() - t0 < 0.4
    t0 = time.monotonic()
    assert daemon.recv(t0 - 1.0) is None             # a past deadline is a poll
    assert time.monotonic() - t0 < 0.05


def test_flood_of_ignored_traffic_does_not_stretch_the_deadline(pair, raw):
    daemon, _, port = pair
    foreign = frame_bytes(vehicle_heartbeat(), sysid=42)
    stop = threading.Event()

    def flood():
        end = time.monotonic() + 2.0                 # bounded even if the test fails
        while not stop.is_set() and time.monotonic() < end:
            raw.sendto(foreign, (LOCALHOST, port))
            raw.sendto(b"\x00garbage\x01" * 8, (LOCALHOST, port))

    t = threading.Thread(target=flood, daemon=True)
    t.start()
    try:
        time.sleep(0.05)
        t0 = time.monotonic()
        assert daemon.recv(t0 + 0.2) is None
        assert time.monotonic() - t0 < 0.3
    finally:
        stop.set()
        t.join(timeout=3.0)
    assert daemon.counters.foreign_system > 0 and daemon.counters.bad_data > 0


# ---- faults ---------------------------------------------------------------------------------
def test_garbage_bad_crc_and_truncation_are_counted_not_raised(pair, raw):
    daemon, _, port = pair
    rng = np.random.default_rng(11)
    good = frame_bytes(vehicle_heartbeat())
    bad_crc = bytearray(good)
    bad_crc[-1] ^= 0xFF
    clean_garbage = bytes(b for b in rng.bytes(300) if b not in (0xFD, 0xFE))
    raw.sendto(bytes(bad_crc), (LOCALHOST, port))               # a bad CRC alone first:
    drain_until(daemon, lambda: daemon.counters.bad_data >= 1)
    assert daemon.counters.bad_data == 1 and "CRC" in daemon.counters.last_bad_reason
    for dgram in (rng.bytes(300), good[:-4], good,                        # one of each
                  clean_garbage + good, good[:7], good):                  # spliced, cut
        raw.sendto(dgram, (LOCALHOST, port))
    got = drain_until(daemon, lambda: daemon.counters.accepted >= 3)
    assert [m.get_type() for m in got] == ["HEARTBEAT"] * 3
    c = daemon.counters
    assert c.bad_data >= 3                           # random bytes, bad CRC, spliced garbage
    assert c.truncated >= 2                          # the two cut frames, dropped whole


def test_high_rate_faults_lose_no_good_message(pair, raw):
    daemon, vehicle, port = pair
    rng = np.random.default_rng(12)
    good = frame_bytes(vehicle_heartbeat())
    for i in range(50):
        vehicle.send(codec.encode_attitude(0.1 * i, 0.1, 0.0, 0.0))
        for dgram in (rng.bytes(40), good[:-3], frame_bytes(vehicle_heartbeat(), sysid=9),
                      frame_bytes(codec.encode_heartbeat(6, 8, 0, 0), sysid=1)[:-1] + b"\x00"):
            raw.sendto(dgram, (LOCALHOST, port))
    got = drain_until(daemon, lambda: daemon.counters.accepted >= 50
                      and daemon.counters.foreign_system >= 50, timeout_s=5.0)
    atts = [codec.decode(m) for m in got if m.get_type() == "ATTITUDE"]
    assert len(atts) == 50
    assert [a.time_boot_s for a in atts] == pytest.approx([0.1 * i for i in range(50)])
    assert daemon.counters.foreign_system == 50 and daemon.counters.truncated >= 50


def test_foreign_systems_unknown_ids_and_misaddressed_messages_ignored(pair, links, raw):
    daemon, vehicle, port = pair
    intruder = links(f"udpout:{LOCALHOST}:{port}", source_system=7, source_component=1)
    intruder.send(vehicle_heartbeat())
    from pymavlink.dialects.v20 import ardupilotmega  # an id our dialect does not know

    raw.sendto(bytes(ardupilotmega.MAVLink_ahrs_message(0, 0, 0, 0, 0, 0, 0).pack(
        ardupilotmega.MAVLink(None, 1, 1))), (LOCALHOST, port))
    vehicle.send(codec.encode_command_long(9, 1, codec.MAV_CMD_DO_SET_MODE, (1, 15)))
    vehicle.send(vehicle_heartbeat())
    hb = wait_for(daemon, lambda m: True)
    assert hb.get_type() == "HEARTBEAT" and hb.get_srcSystem() == 1
    c = daemon.counters
    assert (c.foreign_system, c.unknown_id, c.not_for_us) == (1, 1, 1)


# ---- signing --------------------------------------------------------------------------------
@pytest.fixture
def signed_pair(links):
    port = free_udp_port()
    daemon = links(f"udpin:{LOCALHOST}:{port}", source_system=1, source_component=191,
                   target_system=1, signing=Signing(KEY))
    vehicle = links(f"udpout:{LOCALHOST}:{port}", source_system=1, source_component=1,
                    signing=Signing(KEY))
    vehicle.send(vehicle_heartbeat())
    assert wait_for(daemon, is_type("HEARTBEAT")).get_signed()
    vehicle_port = vehicle._conn.port.getsockname()[1]
    return daemon, vehicle, vehicle_port


def attitude_command(bank_rad=0.2):
    return codec.encode_attitude_target(1.0, bank_rad, 0.5, target_system=1, target_component=1,
                                        type_mask=codec.TYPE_MASK_ARDUPLANE)


def test_signed_commands_accepted(signed_pair):
    daemon, vehicle, _ = signed_pair
    daemon.send(attitude_command())
    cmd = wait_for(vehicle, is_type("SET_ATTITUDE_TARGET"))
    assert cmd.get_signed()
    assert codec.decode(cmd).roll_rad == pytest.approx(0.2, abs=1e-6)
    sc = vehicle.signing_counters()
    assert sc.good_signatures >= 1 and sc.rejected == 0


def test_unsigned_wrongly_signed_and_replayed_commands_rejected(signed_pair, raw):
    daemon, vehicle, vport = signed_pair
    to_vehicle = (LOCALHOST, vport)
    raw.sendto(frame_bytes(attitude_command(0.5), compid=191), to_vehicle)            # unsigned
    raw.sendto(frame_bytes(attitude_command(0.5), compid=191, key=WRONG_KEY), to_vehicle)
    replay = frame_bytes(attitude_command(0.4), compid=192, key=KEY)
    raw.sendto(replay, to_vehicle)                                                     # good
    raw.sendto(replay, to_vehicle)                                                     # replay
    raw.sendto(frame_bytes(fovtrack.MAVLink_radio_status_message(1, 2, 3, 4, 5, 6, 7)),
               to_vehicle)                                       # unsigned, but allowed
    got = drain_until(vehicle, lambda: vehicle.counters.bad_signature >= 3
                      and vehicle.counters.accepted >= 2)
    assert sorted(m.get_type() for m in got) == ["RADIO_STATUS", "SET_ATTITUDE_TARGET"]
    assert codec.decode(next(m for m in got if m.get_signed())).roll_rad == pytest.approx(0.4,
                                                                                       abs=1e-6)
    sc = vehicle.signing_counters()
    assert (sc.rejected_unsigned, sc.rejected_bad_signature) == (1, 2)   # wrong key + replay
    assert sc.bad_signatures == 2 and sc.accepted_unsigned == 1 and sc.rejected == 3
    assert vehicle.counters.bad_signature == 3
    # and the vehicle flies on: the daemon's next signed command still gets through
    daemon.send(attitude_command(0.1))
    assert codec.decode(wait_for(vehicle, is_type("SET_ATTITUDE_TARGET"))).roll_rad \
        == pytest.approx(0.1, abs=1e-6)


def test_forged_future_timestamp_does_not_lock_out_the_real_sender(signed_pair, raw):
    """A wrongly signed frame an hour ahead on the daemon's own stream (link 0, 1, 191)."""
    daemon, vehicle, vport = signed_pair
    raw.sendto(frame_bytes(attitude_command(0.5), compid=191, key=WRONG_KEY, ahead_s=3600.0),
               (LOCALHOST, vport))
    drain_until(vehicle, lambda: vehicle.counters.bad_signature >= 1)
    daemon.send(attitude_command(0.3))
    cmd = wait_for(vehicle, is_type("SET_ATTITUDE_TARGET"))
    assert cmd.get_signed() and codec.decode(cmd).roll_rad == pytest.approx(0.3, abs=1e-6)


def test_unsigned_peer_is_not_heard_by_a_signed_link(links):
    port = free_udp_port()
    daemon = links(f"udpin:{LOCALHOST}:{port}", source_system=1, source_component=191,
                   signing=Signing(KEY))
    plain = links(f"udpout:{LOCALHOST}:{port}", source_system=1, source_component=1)
    for _ in range(3):
        plain.send(vehicle_heartbeat())
    drain_until(daemon, lambda: daemon.counters.bad_signature >= 3)
    assert daemon.counters.accepted == 0 and daemon.signing_counters().rejected_unsigned == 3


# ---- tlog -----------------------------------------------------------------------------------
def test_tlog_readable_by_pymavlink(links, tmp_path):
    port = free_udp_port()
    path = tmp_path / "run.tlog"
    daemon = links(f"udpin:{LOCALHOST}:{port}", source_system=1, source_component=191,
                   tlog=path)
    vehicle = links(f"udpout:{LOCALHOST}:{port}", source_system=1, source_component=1)
    vehicle.send(vehicle_heartbeat())
    wait_for(daemon, is_type("HEARTBEAT"))
    daemon.send(daemon_heartbeat())
    daemon.send(attitude_command())
    daemon.close()
    reader = ("import sys\nfrom pymavlink import mavutil\n"
              "m = mavutil.mavlink_connection(sys.argv[1])\nseen = []\n"
              "while (msg := m.recv_match(blocking=False)) is not None:\n"
              "    seen.append(msg.get_type())\nprint(' '.join(seen))\n")
    out = subprocess.run([sys.executable, "-c", reader, str(path)], capture_output=True,
                         text=True, timeout=30, env=os.environ | {"MAVLINK20": "1"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["HEARTBEAT", "HEARTBEAT", "SET_ATTITUDE_TARGET"]


# ---- forwarding -----------------------------------------------------------------------------
def test_forward_resends_the_frame_as_it_came_signature_and_all(links):
    """A relay (the sim vehicle) forwards a signed command heard on one link to another: the
    receiver gets the sender's ids, sequence and signature, and accepts it with the key."""
    p_in, p_out = free_udp_port(), free_udp_port()
    relay_in = links(f"udpin:{LOCALHOST}:{p_in}", source_system=1, source_component=1,
                     signing=Signing(KEY), drop_not_for_us=False)
    relay_out = links(f"udpout:{LOCALHOST}:{p_out}", source_system=1, source_component=1,
                      signing=Signing(KEY))
    gcs = links(f"udpout:{LOCALHOST}:{p_in}", source_system=255, source_component=190,
                signing=Signing(KEY))
    daemon = links(f"udpin:{LOCALHOST}:{p_out}", source_system=1, source_component=191,
                   signing=Signing(KEY))
    for _ in range(3):                                  # the sender's sequence moves on
        gcs.send(codec.encode_command_long(1, 191, 195, (1.0, 2.0)))
    heard = wait_for(relay_in, is_type("COMMAND_LONG"))
    assert relay_out.forward(heard) and relay_out.counters.sent == 1
    got = wait_for(daemon, is_type("COMMAND_LONG"))
    assert bytes(got.get_msgbuf()) == bytes(heard.get_msgbuf())
    assert (got.get_srcSystem(), got.get_srcComponent(), got.get_seq()) == (255, 190, 0)
    assert got.get_signed() and got.get_link_id() == heard.get_link_id()
    assert daemon.signing_counters().rejected == 0
