"""A hostile network around the links: replays across links, and who a listening link answers.

Real UDP sockets on ephemeral ports; the signing peer is stock pymavlink (its own v2.0 common
dialect and its own signing code, no code of ours), the junk comes from raw sockets. Every wait
is bounded by a wall-clock backstop.
"""

from __future__ import annotations

import socket
import time

import pytest
from pymavlink.dialects.v20 import common as stock

from bridge import codec
from bridge.link import PEER_SILENT_S, Link, free_udp_port
from bridge.signing import (
    ALLOW_UNSIGNED_PX4,
    Signing,
    SigningSession,
    key_from_passphrase,
    wall_timestamp,
)
from guidance.config import Config
from sim_vehicle.server import SimServer, SimSettings

pytestmark = pytest.mark.scenario

LOCALHOST = "127.0.0.1"
KEY = key_from_passphrase("hostile links test key")


class WaitTimeout(AssertionError):
    """A bounded wait ran out of wall time."""


class StockPeer:
    """A MAVLink 2 peer on its own UDP socket, packing and signing with stock pymavlink."""

    def __init__(self, sysid: int, compid: int, key: bytes | None = None, link_id: int = 0,
                 port: int = 0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((LOCALHOST, port))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.mav = stock.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = wall_timestamp(time.time())
        self.sent: list[bytes] = []          # what an eavesdropper on its link captures

    def frame(self, msg) -> bytes:
        buf = bytes(msg.pack(self.mav))
        self.sent.append(buf)
        return buf

    def send(self, msg, port: int) -> None:
        self.sock.sendto(self.frame(msg), (LOCALHOST, port))

    def datagrams(self, timeout_s: float = 0.3) -> list[bytes]:
        """Everything that arrives within ``timeout_s``."""
        got, end = [], time.monotonic() + timeout_s
        while time.monotonic() < end:
            try:
                got.append(self.sock.recv(65535))
            except BlockingIOError:
                time.sleep(0.01)
        return got

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def closing():
    things = []
    yield lambda x: things.append(x) or x
    for x in things:
        x.close()


def set_mode_guided():
    return stock.MAVLink_command_long_message(1, 1, stock.MAV_CMD_DO_SET_MODE, 0, 1, 15, 0, 0, 0,
                                              0, 0)


def stock_vehicle_heartbeat():
    return stock.MAVLink_heartbeat_message(stock.MAV_TYPE_FIXED_WING,
                                           stock.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                           stock.MAV_MODE_FLAG_SAFETY_ARMED, 15, 4, 3)


def stock_gcs_heartbeat():
    return stock.MAVLink_heartbeat_message(stock.MAV_TYPE_GCS, stock.MAV_AUTOPILOT_INVALID,
                                           0, 0, 0, 3)


def poll_until(poll, cond, timeout_s: float = 3.0) -> None:
    backstop = time.monotonic() + timeout_s
    while not cond():
        if time.monotonic() >= backstop:
            raise WaitTimeout(f"condition not met within {timeout_s} s")
        poll()
        time.sleep(0.005)


def drain(link: Link, wall_s: float = 0.3) -> list:
    got, end = [], time.monotonic() + wall_s
    while time.monotonic() < end:
        msg = link.recv(min(time.monotonic() + 0.05, end))
        if msg is not None:
            got.append(msg)
    return got


# ---- signing across links -------------------------------------------------------------------
def test_sim_vehicle_refuses_on_its_out_link_what_was_signed_for_its_first(closing):
    """The daemon's signed commands on link 1, captured and replayed into the --out link (as
    from the ground station's side): all refused there, and both real peers fly on."""
    daemon, gcs = closing(StockPeer(1, 191, KEY)), closing(StockPeer(255, 190, KEY))
    sim = closing(SimServer(Config(), 0, f"udpout:{LOCALHOST}:{daemon.port}",
                            outs=(f"udpout:{LOCALHOST}:{gcs.port}",),
                            settings=SimSettings(start="now"), signing_key=KEY))
    first, out = sim.links
    sim._send_heartbeats()                   # its sockets get their ports
    port1, port2 = (link._conn.port.getsockname()[1] for link in sim.links)

    def commands():
        return sum(sim.counters.commands.values())

    n = 20
    for _ in range(n):
        daemon.send(set_mode_guided(), port1)
    poll_until(sim._poll_all, lambda: commands() == n)
    for buf in daemon.sent:                                    # the replay, into link 2
        gcs.sock.sendto(buf, (LOCALHOST, port2))
    poll_until(sim._poll_all, lambda: out.counters.frames == n)
    assert commands() == n and out.counters.bad_signature == n     # every replay refused
    assert out.signing_counters().rejected_bad_signature == n
    gcs.send(set_mode_guided(), port2)                         # the real peers still get in
    daemon.send(set_mode_guided(), port1)
    poll_until(sim._poll_all, lambda: commands() == n + 2)
    assert first.signing.link_id != out.signing.link_id
    print(f"issue 10 case 6: {n} signed commands captured on link 1, replayed into --out: "
          f"accepted {commands() - n - 2} of {n}, refused as bad signature "
          f"{out.counters.bad_signature}; the real peers after: 2 of 2 accepted")


def test_one_session_one_stream_table_and_one_outgoing_clock(closing):
    """A frame accepted on link A is old on link B; frames sent on both links carry one
    increasing timestamp, each link under its own link id."""
    session = SigningSession(KEY)
    pa, pb = free_udp_port(), free_udp_port()
    a = closing(Link(f"udpin:{LOCALHOST}:{pa}", source_system=1, source_component=1,
                     signing=session.signing()))
    b = closing(Link(f"udpin:{LOCALHOST}:{pb}", source_system=1, source_component=1,
                     signing=session.signing()))
    peer = closing(StockPeer(1, 191, KEY))
    peer.send(stock_gcs_heartbeat(), pa)
    assert len([m for m in drain(a) if m.get_signed()]) == 1
    peer.sock.sendto(peer.sent[-1], (LOCALHOST, pb))           # the same frame on link B
    assert drain(b) == [] and b.counters.bad_signature == 1
    peer.send(stock_gcs_heartbeat(), pb)                       # a newer one is fine on B
    assert len(drain(b)) == 1
    stamps = []
    for _ in range(3):
        for link in (a, b):
            link.send(codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING,
                                             codec.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 15))
    for buf in peer.datagrams():
        link_id = buf[-13]
        stamps.append((int.from_bytes(buf[-12:-6], "little"), link_id))
    assert len(stamps) == 6 and {lid for _, lid in stamps} == {0, 1}
    assert len({t for t, _ in stamps}) == 6                    # never one timestamp twice


def test_sessions_refuse_a_link_under_another_key():
    with pytest.raises(ValueError, match="session"):
        Signing(key_from_passphrase("other"), session=SigningSession(KEY))


# ---- whom a listening link answers ----------------------------------------------------------
def _junk_senders(closing, port: int, n: int) -> list[StockPeer]:
    """A port scan: empty probes, garbage, half frames, and valid frames of another system and
    of a ground station of the vehicle's system."""
    senders = []
    for i in range(n):
        s = closing(StockPeer(255 if i % 2 else 1, 190))
        kind = i % 5
        if kind == 0:
            s.sock.sendto(b"", (LOCALHOST, port))
        elif kind == 1:
            s.sock.sendto(b"GET / HTTP/1.0\r\n\r\n", (LOCALHOST, port))
        elif kind == 2:
            s.sock.sendto(b"\xfd\x09" + b"\x01" * 9, (LOCALHOST, port))
        else:
            s.send(stock_gcs_heartbeat(), port)
        senders.append(s)
    return senders


def _answered(senders: list[StockPeer]) -> int:
    return sum(bool(s.datagrams(0.02)) for s in senders)


def test_daemon_link_answers_the_vehicle_alone(closing):
    """``reply_to="vehicle"``: after 60 junk senders (a quarter of them valid ground-station
    heartbeats of the vehicle's system) only the vehicle gets the daemon's frames."""
    port = free_udp_port()
    daemon = closing(Link(f"udp:{LOCALHOST}:{port}", source_system=1, source_component=191,
                          target_system=1, reply_to="vehicle"))
    junk = _junk_senders(closing, port, 30)
    vehicle = closing(StockPeer(1, 1))
    vehicle.send(stock_vehicle_heartbeat(), port)
    junk += _junk_senders(closing, port, 30)
    drain(daemon, 0.5)
    assert daemon.answered == [(LOCALHOST, vehicle.port)]
    for _ in range(5):
        daemon.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                           codec.MAV_AUTOPILOT_INVALID, 0, 0))
    assert len(vehicle.datagrams()) == 5
    assert _answered(junk) == 0
    print(f"issue 10 case 6: daemon link (reply_to=vehicle), 60 junk senders and the vehicle: "
          f"addresses answered {len(daemon.answered)} (the vehicle), junk senders answered "
          f"{_answered(junk)} of {len(junk)}")


def test_listening_link_answers_no_junk_sender(closing):
    """The default (``"senders"``): garbage, cut frames and other systems' frames make no one a
    peer; a ground station of our system that sent a valid frame is answered."""
    port = free_udp_port()
    link = closing(Link(f"udp:{LOCALHOST}:{port}", source_system=1, source_component=1,
                        target_system=1))
    junk = _junk_senders(closing, port, 40)
    drain(link, 0.5)
    link.send(codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING,
                                     codec.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 15))
    heard = [s for i, s in enumerate(junk) if i % 5 >= 3 and i % 2 == 0]   # GCS of system 1
    assert sorted(link.answered) == sorted((LOCALHOST, s.port) for s in heard)
    assert _answered([s for s in junk if s not in heard]) == 0
    assert _answered(heard) == len(heard)
    print(f"issue 10 case 6: listening link (reply_to=senders), 40 junk senders: answered "
          f"{len(link.answered)} (the {len(heard)} valid frames of our system's GCS), others "
          f"answered {_answered([s for s in junk if s not in heard])} of {len(junk) - len(heard)}")


def test_signed_link_is_not_made_to_answer_by_unsigned_frames_it_lets_through(closing):
    """PX4's policy lets unsigned HEARTBEATs in; they choose no peer, a signed one does."""
    port = free_udp_port()
    daemon = closing(Link(f"udp:{LOCALHOST}:{port}", source_system=1, source_component=191,
                          target_system=1, reply_to="vehicle",
                          signing=SigningSession(KEY).signing(
                              allow_unsigned_ids=ALLOW_UNSIGNED_PX4)))
    forger, vehicle = closing(StockPeer(1, 1)), closing(StockPeer(1, 1, KEY))
    forger.send(stock_vehicle_heartbeat(), port)
    assert [m.get_signed() for m in drain(daemon)] == [False]   # let in, but no peer
    assert daemon.answered == [] and not daemon.peer_known
    vehicle.send(stock_vehicle_heartbeat(), port)
    drain(daemon)
    assert daemon.answered == [(LOCALHOST, vehicle.port)]


def test_vehicle_address_held_while_it_talks_and_moved_after_silence(closing):
    now = [100.0]
    port = free_udp_port()
    daemon = closing(Link(f"udp:{LOCALHOST}:{port}", source_system=1, source_component=191,
                          target_system=1, reply_to="vehicle", clock=lambda: now[0]))
    vehicle, other = closing(StockPeer(1, 1)), closing(StockPeer(1, 1))

    def hear(peer):
        peer.send(stock_vehicle_heartbeat(), port)
        backstop = time.monotonic() + 3.0
        while daemon.recv(now[0]) is None:
            assert time.monotonic() < backstop, "heartbeat not received"

    hear(vehicle)
    now[0] += PEER_SILENT_S - 1.0
    hear(other)                                   # a second "vehicle" while the first talks
    assert daemon.answered == [(LOCALHOST, vehicle.port)]
    now[0] += PEER_SILENT_S + 0.1                 # the first went quiet (rebooted elsewhere)
    hear(other)
    assert daemon.answered == [(LOCALHOST, other.port)]
