"""MAVSDK (the ``mavsdk`` package of the test extras, 4.x: the C++ library through ctypes, no
mavsdk_server) on sim-vehicle's ``--out``: it takes the sim for an autopilot and reads its
telemetry, first while the clock waits for the controller (the state of time 0, exactly the
world's), then flying (the values the sim sends on its primary link).

What MAVSDK 4.1 makes of ArduPlane's modes: RTL is RETURN_TO_LAUNCH and LOITER is HOLD; GUIDED
has no FlightMode of its own (UNKNOWN).
"""

from __future__ import annotations

import math
import time

import mavsdk  # in the test extras, pinned to 4.x: missing, these fail (never skip)
import pytest
from mavsdk.plugins.telemetry import FlightMode, Telemetry
from sitl_support import LOCALHOST, WaitTimeout, start_sim, write_config

from bridge import codec, fields
from bridge.link import Link, free_udp_port
from guidance.config import config_from_dict
from sim_vehicle.vehicle import SimWorld

pytestmark = pytest.mark.scenario

SEED = 0
MAV_CMD_DO_SET_MODE = 176


def until(get, pred, backstop_s: float, what: str):
    """``get()`` until ``pred`` holds for it (WaitTimeout after ``backstop_s`` of wall time)."""
    give_up = time.monotonic() + backstop_s
    while not pred(value := get()):
        if time.monotonic() > give_up:
            raise WaitTimeout(f"{what}: not within {backstop_s} s of wall time; last {value}")
        time.sleep(0.1)
    return value


@pytest.fixture
def rig(tmp_path):
    """The controller's link (listening, as the daemon), the sim, MAVSDK on the sim's --out."""
    cfg = config_from_dict({"scenario": {"duration_s": 120.0}})
    p_ctl, p_gcs = free_udp_port(), free_udp_port()
    ctl = Link(f"udpin:{LOCALHOST}:{p_ctl}", source_system=1, source_component=191)
    sim = start_sim(tmp_path, write_config(tmp_path, cfg), f"udpout:{LOCALHOST}:{p_ctl}",
                    seed=SEED, speedup=4.0, duration_s=120.0,
                    outs=(f"udpout:{LOCALHOST}:{p_gcs}",))
    sdk = mavsdk.Mavsdk(mavsdk.Configuration.create_with_component_type(
        mavsdk.ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://{LOCALHOST}:{p_gcs}")
        system = sdk.first_autopilot(20.0)
        assert system is not None, f"MAVSDK found no autopilot; sim: {sim.text()[-600:]}"
        yield cfg, ctl, sim, Telemetry(system)
    finally:
        sdk.destroy()
        sim.stop()
        ctl.close()


def test_mavsdk_reads_the_waiting_vehicle_then_the_flying_one(rig):
    cfg, ctl, sim, tel = rig
    # waiting: the world at time 0, to the precision of the wire
    w = SimWorld(cfg, SEED)
    u, origin = w.uav, fields.GeoOrigin(cfg.origin.lat_deg, cfg.origin.lon_deg,
                                        cfg.origin.alt_amsl_m)
    lat, lon, _ = origin.to_geodetic(u.north_m, u.east_m, -w.altitude_m)
    pos = until(tel.position, lambda p: not math.isnan(p.latitude_deg), 15.0, "a position")
    assert pos.latitude_deg == pytest.approx(lat, abs=2e-7)
    assert pos.longitude_deg == pytest.approx(lon, abs=2e-7)
    assert pos.relative_altitude_m == pytest.approx(w.altitude_m, abs=0.01)
    assert pos.absolute_altitude_m == pytest.approx(cfg.origin.alt_amsl_m + w.altitude_m, abs=0.01)
    att = until(tel.attitude_euler, lambda a: not math.isnan(a.yaw_deg), 5.0, "an attitude")
    assert att.timestamp_us == 0                                      # the clock stands
    assert att.roll_deg == pytest.approx(math.degrees(u.bank_rad), abs=0.01)
    assert att.yaw_deg % 360 == pytest.approx(math.degrees(u.heading_rad) % 360, abs=0.01)
    bat = until(tel.battery, lambda b: not math.isnan(b.voltage_v), 5.0, "the battery")
    assert bat.voltage_v == pytest.approx(w.battery.voltage_v, abs=0.01)
    assert bat.remaining_percent == pytest.approx(w.battery.remaining_pct, abs=1.0)
    assert not tel.armed()
    assert "flying" not in sim.text()
    # the controller's heartbeat starts the clock
    until(lambda: ctl.recv(time.monotonic() + 0.1), lambda m: m is not None, 10.0, "the sim")
    ctl.send(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                    codec.MAV_AUTOPILOT_INVALID, 0, 0))
    until(tel.attitude_euler, lambda a: a.timestamp_us > 1_000_000, 10.0, "the clock moving")
    assert until(tel.armed, bool, 5.0, "armed")
    # flying: MAVSDK's position is one the sim sent on its primary link
    sent = []
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        m = ctl.recv(end)
        if m is not None and m.get_type() == "GLOBAL_POSITION_INT":
            sent.append(codec.decode(m))
    pos = tel.position()
    assert sent and min(math.hypot(g.lat_deg - pos.latitude_deg, g.lon_deg - pos.longitude_deg)
                        for g in sent) < 2e-7
    assert pos.relative_altitude_m == pytest.approx(w.altitude_m, abs=1.0)
    # modes, as the controller sets them
    for custom, mode in ((codec.ARDUPLANE_MODE_RTL, FlightMode.RETURN_TO_LAUNCH),
                         (codec.ARDUPLANE_MODE_LOITER, FlightMode.HOLD)):
        ctl.send(codec.encode_command_long(1, 1, MAV_CMD_DO_SET_MODE,
                                           (codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom)))
        until(tel.flight_mode, lambda f, mode=mode: f == mode, 5.0, f"flight mode {mode.name}")
