"""The daemon's pure pieces around the vehicle: the mode state machine (``Handover``) and what
it knows of its own aircraft (``VehicleState``), against hand-worked sequences."""

from __future__ import annotations

import math

import pytest

from bridge import codec, profiles
from bridge.fields import GeoOrigin
from guidance.handover import ASKING, IN_CONTROL, PILOT, WAITING, Handover
from guidance.vehicle_state import LOCAL_GRACE_S, VehicleState

pytestmark = pytest.mark.unit


def test_asks_with_backoff_until_the_heartbeat_shows_the_mode():
    h = Handover("GUIDED", retry_s=2.0, retry_max_s=8.0)
    assert h.state == WAITING and not h.streaming and not h.ask_now(0.0, 0.0)
    assert "asking" in h.on_heartbeat(0.0, in_mode=False)
    asks = [t for t in (x * 0.5 for x in range(60)) if h.ask_now(t, 10.0)]
    assert asks == [0.0, 2.0, 6.0, 14.0, 22.0]                # 2, 4, 8, 8 s apart
    h.on_ack(accepted=True)                                   # the ACK alone ends nothing
    assert h.state == ASKING and h.streaming and not h.commanding
    assert "commanding" in h.on_heartbeat(30.0, in_mode=True)
    assert h.commanding and h.entries == 1 and not h.ask_now(40.0, 10.0)
    assert h.on_heartbeat(31.0, in_mode=True) is None          # said once


def test_prestream_before_the_first_request():
    h = Handover("OFFBOARD", prestream_s=1.0)
    h.on_heartbeat(5.0, in_mode=False)
    assert not h.ask_now(5.5, 0.5) and not h.ask_now(6.0, 0.9)
    assert h.ask_now(6.0, 1.0) and h.requests == 1


def test_never_fights_the_pilot():
    h = Handover("GUIDED")
    h.on_heartbeat(0.0, in_mode=False)
    h.ask_now(0.0, 0.0)
    h.on_heartbeat(1.0, in_mode=True)
    assert "stopped commanding" in h.on_heartbeat(10.0, in_mode=False)
    assert h.state == PILOT and not h.commanding and not h.streaming
    assert not any(h.ask_now(t, 100.0) for t in range(10, 200))
    assert h.on_heartbeat(11.0, in_mode=False) is None
    h.on_heartbeat(300.0, in_mode=True)
    assert h.state == IN_CONTROL and h.entries == 2 and h.exits == 1 and h.requests == 1


def test_px4_keeps_the_stream_for_the_pilot_to_hand_back():
    h = Handover("OFFBOARD", stream_outside_mode=True)
    h.on_heartbeat(0.0, in_mode=True)
    h.on_heartbeat(1.0, in_mode=False)
    assert h.state == PILOT and h.streaming and not h.commanding


def test_no_set_mode_waits_for_the_pilot():
    h = Handover("GUIDED", set_mode=False)
    assert "waiting for the pilot" in h.on_heartbeat(0.0, in_mode=False)
    assert not h.ask_now(100.0, 100.0) and not h.streaming
    h.on_heartbeat(2.0, in_mode=True)
    assert h.commanding


def test_profiles_read_their_mode_from_the_heartbeat():
    def hb(autopilot, custom):
        return codec.Heartbeat(codec.MAV_TYPE_FIXED_WING, autopilot, 0, custom, 4)

    ap, px4 = profiles.ARDUPILOT, profiles.PX4
    assert ap.in_control_mode(hb(codec.MAV_AUTOPILOT_ARDUPILOTMEGA, 15))
    assert not ap.in_control_mode(hb(codec.MAV_AUTOPILOT_ARDUPILOTMEGA, 12))
    assert not ap.in_control_mode(hb(codec.MAV_AUTOPILOT_PX4, 15))
    assert px4.in_control_mode(hb(codec.MAV_AUTOPILOT_PX4, 6 << 16))
    assert px4.in_control_mode(hb(codec.MAV_AUTOPILOT_PX4, (6 << 16) | (1 << 24)))  # any sub
    assert not px4.in_control_mode(hb(codec.MAV_AUTOPILOT_PX4, (4 << 16) | (3 << 24)))
    assert profiles.arduplane_axes(ap.type_mask) == profiles.AxesUsed(True, False, False,
                                                                      False)
    assert profiles.px4_axes(px4.type_mask) == profiles.AxesUsed(True, True, True, True)
    assert ap.speed_height == "autopilot" and px4.speed_height == "daemon"


# ---- VehicleState ---------------------------------------------------------------------------
ORIGIN = GeoOrigin(39.0, -84.0, 300.0)


def _lpn(n, e, d=-500.0, vn=20.0, ve=0.0):
    return codec.LocalPosition(0.0, n, e, d, vn, ve, 0.0)


def _gpi(origin, n, e, rel=500.0, vn=20.0, ve=0.0):
    lat, lon, alt = origin.to_geodetic(n, e, -rel)
    return codec.GlobalPosition(0.0, lat, lon, alt, rel, vn, ve, 0.0, None)


def test_local_position_first_airspeed_for_speed_course_from_ground_velocity():
    s = VehicleState(ORIGIN)
    s.on_local(1.0, _lpn(100.0, 50.0, vn=15.0, ve=15.0))
    u = s.latest
    assert (u.north_m, u.east_m) == (100.0, 50.0) and s.source == "local"
    assert u.speed_m_s == pytest.approx(math.hypot(15.0, 15.0))      # no VFR_HUD: ground
    assert u.course_rad == pytest.approx(math.pi / 4)
    s.on_vfr_hud(1.05, codec.VfrHud(18.0, 21.2, 45.0, 0.5, 800.0, 0.3))
    s.on_local(1.1, _lpn(102.0, 52.0, vn=15.0, ve=15.0))
    assert s.latest.speed_m_s == 18.0 and s.airspeed_m_s(1.1) == 18.0
    assert s.height_m(1.1) == 500.0 and s.climb_m_s(1.1) == 0.0     # the newest: LPN vz
    assert s.airspeed_m_s(3.0) is None                                  # stale
    assert s.sample_at(1.05).t_s == 1.0 and s.sample_at(0.5) is None


def test_without_airspeed_the_speed_loop_gets_the_ground_speed_said_once():
    s = VehicleState(ORIGIN)
    s.on_vfr_hud(1.0, codec.VfrHud(18.0, 21.2, 45.0, 0.5, 800.0, 0.3))
    s.on_local(1.0, _lpn(0.0, 0.0, vn=12.0, ve=9.0))
    assert s.airspeed_or_ground_m_s(1.5) == 18.0 and not s.notes      # the airspeed, fresh
    s.on_local(2.5, _lpn(30.0, 20.0, vn=12.0, ve=9.0))                # VFR_HUD has stopped
    assert s.airspeed_or_ground_m_s(2.6) == pytest.approx(15.0)        # hypot(12, 9)
    assert s.airspeed_or_ground_m_s(2.7) == pytest.approx(15.0)
    assert len(s.notes) == 1 and "ground speed" in s.notes[0]
    assert s.airspeed_or_ground_m_s(4.0) is None                       # no position either


def test_global_position_waits_then_maps_about_the_vehicles_own_origin():
    vehicle_origin = codec.GpsOrigin(-35.363261, 149.165230, 584.0)
    o = GeoOrigin(vehicle_origin.lat_deg, vehicle_origin.lon_deg, vehicle_origin.alt_amsl_m)
    s = VehicleState(ORIGIN)
    s.on_origin(vehicle_origin)
    s.on_global(0.0, _gpi(o, 200.0, -300.0))
    assert s.latest is None                                          # local may still come
    s.on_global(LOCAL_GRACE_S, _gpi(o, 200.0, -300.0))
    assert s.source == "global"
    assert (s.latest.north_m, s.latest.east_m) == (pytest.approx(200.0, abs=0.05),
                                                   pytest.approx(-300.0, abs=0.05))
    assert len(s.notes) == 1 and "GPS_GLOBAL_ORIGIN" in s.notes[0]
    s.on_local(LOCAL_GRACE_S + 0.1, _lpn(205.0, -300.0))             # local takes over
    assert s.source == "local" and s.sample_at(LOCAL_GRACE_S) is None  # frames never mix
    assert "local frame" in s.notes[-1]
    s.on_global(LOCAL_GRACE_S + 0.2, _gpi(o, 0.0, 0.0, rel=480.0))
    assert s.latest.north_m == 205.0 and s.height_m(LOCAL_GRACE_S + 0.2) == 480.0


def test_global_position_without_any_origin_uses_the_configured_one():
    s = VehicleState(ORIGIN)
    for t in (0.0, 1.0, 2.0, 3.0, 4.0):
        s.on_global(t, _gpi(ORIGIN, 10.0 * t, 0.0))
    assert s.latest.north_m == pytest.approx(40.0, abs=0.05)
    assert len(s.notes) == 1 and "configured origin" in s.notes[0]
