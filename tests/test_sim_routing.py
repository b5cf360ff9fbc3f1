"""sim_vehicle.routing: ArduPilot's routing rules, link by link (the pure table), and what the
sim server does with them over in-process links: a ground station's command reaches the
daemon, the daemon's answer only the station, and the vehicle acknowledges none of it."""

from __future__ import annotations

import time

import pytest

from bridge import codec
from bridge.loopback import LoopbackNet
from guidance.config import Config
from sim_vehicle.routing import MAX_ROUTES, Route, Router
from sim_vehicle.server import SimServer, SimSettings

pytestmark = pytest.mark.unit

DAEMON, GCS, CAMERA = (1, 191), (255, 190), (1, 100)
PRIMARY, OUT, OUT2 = 0, 1, 2


@pytest.fixture
def router():
    """Three links: the daemon heard on the primary, a ground station on the first output."""
    r = Router(3)
    r.route(PRIMARY, DAEMON, "HEARTBEAT")
    r.route(OUT, GCS, "HEARTBEAT")
    return r


def test_a_heartbeat_goes_everywhere_but_where_its_sender_is(router):
    assert router.route(PRIMARY, DAEMON, "HEARTBEAT") == Route(True, (OUT, OUT2))
    assert router.route(OUT, GCS, "HEARTBEAT") == Route(True, (PRIMARY, OUT2))


def test_a_command_for_the_daemon_goes_to_its_link_alone_and_is_not_ours(router):
    assert router.route(OUT, GCS, "COMMAND_LONG", 1, 191) == Route(False, (PRIMARY,))
    # its answer, to the station: only the station's link
    assert router.route(PRIMARY, DAEMON, "COMMAND_ACK", 255, 190) == Route(False, (OUT,))
    # to another component of that system: still where the system was heard (ArduPilot's 2c)
    assert router.route(PRIMARY, DAEMON, "COMMAND_ACK", 255, 1) == Route(False, (OUT,))


def test_what_is_for_us_stays_here(router):
    for comp in (1, 100):
        assert router.route(OUT, GCS, "COMMAND_LONG", 1, comp) == Route(True)
        assert router.route(PRIMARY, DAEMON, "SET_ATTITUDE_TARGET", 1, comp) == Route(True)


def test_broadcasts_are_ours_and_go_to_every_other_link(router):
    assert router.route(PRIMARY, DAEMON, "STATUSTEXT") == Route(True, (OUT, OUT2))
    assert router.route(PRIMARY, DAEMON, "ADSB_VEHICLE") == Route(True, (OUT, OUT2))
    assert router.route(OUT, GCS, "COMMAND_LONG", 0, 0) == Route(True, (PRIMARY, OUT2))
    # our system, any component: ours, and to where a component of ours was heard
    assert router.route(OUT, GCS, "PARAM_REQUEST_LIST", 1, 0) == Route(True, (PRIMARY,))
    assert router.route(PRIMARY, DAEMON, "PARAM_REQUEST_LIST", 1, 0) == Route(True)


def test_nowhere_to_go_is_dropped_and_counted(router):
    assert router.route(OUT, GCS, "COMMAND_LONG", 1, 154) == Route(False)      # a gimbal: unheard
    assert router.route(PRIMARY, DAEMON, "COMMAND_ACK", 42, 1) == Route(False)
    assert router.counters.unroutable == 2


def test_radio_our_own_frames_and_system_zero(router):
    assert router.route(OUT, GCS, "RADIO_STATUS") == Route(True)
    assert router.route(OUT, (1, 1), "HEARTBEAT") == Route(True)              # looped back
    assert (1, 1) not in router.routes
    assert router.route(OUT, (0, 5), "HEARTBEAT") == Route(False)
    assert router.counters.bad_source == 1 and (0, 5) not in router.routes


def test_a_sender_heard_on_two_links_is_reached_on_both(router):
    router.route(OUT2, DAEMON, "STATUSTEXT")
    assert router.route(OUT, GCS, "COMMAND_LONG", 1, 191) == Route(False, (PRIMARY, OUT2))
    assert router.heard_on(OUT2)


def test_the_table_is_bounded():
    r = Router(2)
    for sysid in range(1, MAX_ROUTES + 20):
        r.route(1, (sysid + 1, 1), "HEARTBEAT")
    assert len(r.routes) == MAX_ROUTES and r.counters.routes_full == 19
    assert not r.heard_on(0)


def test_a_router_needs_a_link():
    with pytest.raises(ValueError, match="at least one link"):
        Router(0)


# ---- the server: routed over in-process links ---------------------------------------------
def _pump(net, sim, ends, rounds=5):
    got = {end: [] for end in ends}
    for _ in range(rounds):
        sim._poll_all()
        for end in ends:
            while (m := end.recv(net.clock())) is not None:
                got[end].append(m)
    return got


@pytest.fixture
def rig():
    net = LoopbackNet(time.monotonic)
    v1, daemon = net.link(source_system=1, source_component=1), \
        net.link(source_system=1, source_component=191)
    v2, gcs = net.link(source_system=1, source_component=1), \
        net.link(source_system=255, source_component=190)
    net.join(v1, daemon)
    net.join(v2, gcs)
    sim = SimServer(Config(), 0, v1, outs=(v2,), settings=SimSettings(start="now"))
    daemon.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                       codec.MAV_AUTOPILOT_INVALID, 0, 0))
    gcs.send(codec.encode_heartbeat(codec.MAV_TYPE_GCS, codec.MAV_AUTOPILOT_INVALID, 0, 0))
    _pump(net, sim, (daemon, gcs))
    yield net, sim, daemon, gcs
    sim.close()


def test_the_station_reaches_the_daemon_and_the_vehicle_stays_out_of_it(rig):
    net, sim, daemon, gcs = rig
    cmd = codec.encode_command_long(1, 191, 195, (0.0,) * 7)         # DO_SET_ROI_LOCATION
    gcs.send(cmd)
    got = _pump(net, sim, (daemon, gcs))
    fwd = [m for m in got[daemon] if m.get_type() == "COMMAND_LONG"]
    assert len(fwd) == 1 and (fwd[0].get_srcSystem(), fwd[0].get_srcComponent()) == GCS
    assert bytes(fwd[0].get_msgbuf()) == bytes(cmd.get_msgbuf())      # the frame as it came
    assert not any(m.get_type() == "COMMAND_ACK" for m in got[gcs])   # the vehicle said nothing
    assert 195 not in sim.counters.commands
    daemon.send(codec.encode_command_ack(195, codec.MAV_RESULT_ACCEPTED, target_system=255,
                                        target_component=190))
    got = _pump(net, sim, (daemon, gcs))
    acks = [m for m in got[gcs] if m.get_type() == "COMMAND_ACK"]
    assert [(a.get_srcComponent(), a.command, a.result) for a in acks] == [(191, 195, 0)]


def test_the_daemons_broadcasts_and_heartbeat_reach_the_station(rig):
    net, sim, daemon, gcs = rig
    daemon.send(codec.encode_statustext(codec.MAV_SEVERITY_WARNING, "track 1 lost"))
    daemon.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                       codec.MAV_AUTOPILOT_INVALID, 0, 0))
    got = _pump(net, sim, (daemon, gcs))
    from_daemon = {m.get_type() for m in got[gcs] if m.get_srcComponent() == 191}
    assert from_daemon == {"STATUSTEXT", "HEARTBEAT"}
    assert not any(m.get_srcComponent() == 191 for m in got[daemon])   # never sent back
    assert sim.summary()["routing"]["forwarded"] >= 3
