"""sim-vehicle's battery failsafe and SYS_STATUS health, as a ground station reads them.

The core (levels, the latch, RTL's bank) against closed forms; the server in process on a
``bridge.loopback`` net and a fake clock, a ground station on the other end (its reading of
SYS_STATUS is MAVProxy's fence module's).
"""

from __future__ import annotations

import math

import pytest
from loopback_sitl import FakeClock

from bridge import codec
from bridge.loopback import LoopbackNet
from guidance.config import Config, ConfigError, config_from_dict, identity_dict
from guidance.models.fuel import FuelTable
from sim_vehicle.server import SimServer, SimSettings
from sim_vehicle.vehicle import (
    CRITICAL,
    GUIDED,
    LOW,
    OK,
    PACK_CAPACITY_MAH,
    PACK_VOLTAGE_V,
    RTL,
    Autopilot,
    battery_level,
    rtl_bank_rad,
)
from sim_vehicle.world import UavState, step_uav

pytestmark = pytest.mark.unit

GEOFENCE = codec.MAV_SYS_STATUS_GEOFENCE
BATTERY = codec.MAV_SYS_STATUS_SENSOR_BATTERY


def _cfg(low: float, critical: float) -> Config:
    return config_from_dict({"sim": {"battery_low_pct": low, "battery_critical_pct": critical}})


# ---- the core -------------------------------------------------------------------------------
def test_levels_below_each_threshold_and_zero_turns_one_off():
    assert [battery_level(r, 20.0, 10.0) for r in (100.0, 20.0, 19.99, 10.0, 9.99, 0.0)] \
        == [OK, OK, LOW, LOW, CRITICAL, CRITICAL]
    assert battery_level(0.0, 0.0, 0.0) == OK                  # both off: empty, nothing said
    assert battery_level(5.0, 0.0, 10.0) == CRITICAL           # no low level, a critical one


def test_failsafe_latches_and_goes_rtl_once():
    ap = Autopilot(_cfg(20.0, 10.0))
    assert [ap.on_battery(r) for r in (50.0, 19.0, 19.0, 25.0)] == [None, LOW, None, None]
    assert ap.battery_level == LOW and ap.mode == GUIDED       # low: said, no action
    assert ap.on_battery(9.0) == CRITICAL and ap.mode == RTL
    ap.mode = GUIDED                                           # a ground station takes over
    assert ap.on_battery(5.0) is None and ap.mode == GUIDED    # ... and keeps it
    assert ap.on_target(1.0, 0.2, True, False)                 # GUIDED takes targets again


def test_rtl_ignores_targets_and_holds_its_speed():
    ap = Autopilot(_cfg(20.0, 10.0))
    ap.on_battery(1.0)
    assert ap.on_target(1.0, 0.3, True, False) is False and ap.targets_ignored == 1
    assert ap.set_speed(22.0) is False
    accel, _, changed = ap.control(1.0, 21.0, 0.02, uav=_uav(1000.0, 0.0, 0.0))
    assert accel == 0.0 and not changed and ap.speed_target_m_s == 21.0


def _uav(n, e, heading, speed=20.0):
    return UavState(n, e, speed, heading, 0.0)


def test_rtl_flies_home_and_circles_there():
    """From 3 km out, heading away: home within two minutes, then a circle of radius
    r = V^2 / (g tan(phi)) whose points all stay within 4 r of home."""
    cfg = _cfg(20.0, 10.0)
    phi = math.radians(cfg.sim.loiter_bank_deg)
    uav, dt = _uav(3000.0, -1000.0, 0.0), 0.02
    r = uav.speed_m_s ** 2 / (9.80665 * math.tan(phi))
    dist = []
    for _ in range(int(400 / dt)):
        uav = step_uav(uav, 0.0, rtl_bank_rad(uav, phi), dt, cfg)
        dist.append(math.hypot(uav.north_m, uav.east_m))
    arrived = next(i for i, d in enumerate(dist) if d <= 2 * r)
    straight_s = (math.hypot(3000.0, 1000.0) - 2 * r) / uav.speed_m_s
    assert arrived * dt < straight_s + 2 * math.pi * r / uav.speed_m_s   # a turn, then home
    assert max(dist[arrived:]) <= 4 * r


# ---- the configuration ----------------------------------------------------------------------
def test_default_levels_leave_every_mission_of_400_s_alone():
    """Flown at the envelope's most power for 400 s, the pack still has more than the low
    level: no default mission ever reaches it (and the keys stay out of the identity)."""
    cfg = Config()
    p_w = FuelTable.paper().power_w(cfg.uav.max_speed_m_s, cfg.uav.max_bank_rad)
    used_pct = 100.0 * (p_w * 400.0 / PACK_VOLTAGE_V / 3.6) / PACK_CAPACITY_MAH   # I = P/U
    assert 100.0 - used_pct > cfg.sim.battery_low_pct > cfg.sim.battery_critical_pct > 0
    assert "battery_low_pct" not in str(identity_dict(cfg))


def test_low_below_critical_refused():
    with pytest.raises(ConfigError, match="sim.battery_low_pct"):
        _cfg(5.0, 10.0)
    assert _cfg(0.0, 10.0).sim.battery_low_pct == 0.0          # no low level at all: fine


# ---- the server, as a ground station sees it ------------------------------------------------
def mavproxy_fence_says(sys_status_msgs) -> list[str]:
    """MAVProxy's fence module on a run of SYS_STATUS (its mavlink_packet, word for word in
    effect: healthy starts True, a clear health bit is a "fence breach")."""
    said, present, enabled, healthy = [], False, False, True
    for m in sys_status_msgs:
        p = m.onboard_control_sensors_present & GEOFENCE == GEOFENCE
        e = m.onboard_control_sensors_enabled & GEOFENCE == GEOFENCE
        h = m.onboard_control_sensors_health & GEOFENCE == GEOFENCE
        said += ["fence present"] if p and not present else []
        said += ["fence enabled"] if e and not enabled else []
        said += ["fence breach"] if healthy and not h else []
        present, enabled, healthy = p, e, h
    return said


@pytest.fixture(scope="module")
def flown():
    """40 s with the low level at 99.5 % and the critical at 99 % (about 12 s and 24 s in),
    a ground station sending roll targets at 10 Hz."""
    wall = FakeClock()
    heard: dict[str, list] = {}
    next_target = [0.0]

    def on_wait(dt_s):
        while (m := gcs.recv(wall())) is not None:
            heard.setdefault(m.get_type(), []).append((sim.world.t_s, m))
        if sim.world.t_s >= next_target[0]:
            gcs.send(codec.encode_attitude_target(sim.world.t_s, 0.2, 0.5, target_system=1,
                                                  target_component=1,
                                                  type_mask=codec.TYPE_MASK_ARDUPLANE))
            next_target[0] = sim.world.t_s + 0.1
        wall.t_s += dt_s

    net = LoopbackNet(wall, on_wait=on_wait)
    link = net.link(name="vehicle", source_system=1, source_component=1, clock=wall)
    gcs = net.link(name="gcs", source_system=255, source_component=190, target_system=1,
                   clock=wall)
    net.join(link, gcs)
    sim = SimServer(_cfg(99.5, 99.0), 0, link,
                    settings=SimSettings(duration_s=40.0, start="now", progress_every_s=1e9),
                    clock=wall)
    sim.run()
    return sim, heard


def test_levels_said_once_each_at_their_charge(flown):
    sim, heard = flown
    texts = [(t, m.severity, m.text) for t, m in heard["STATUSTEXT"]]
    assert [x[2].split(" used")[0] for x in texts] == [
        "Battery 1 is low 14.80V", "Battery 1 is critical 14.80V", "Battery failsafe: mode RTL"]
    used = [float(x[2].split("used ")[1].split(" mAh")[0]) for x in texts[:2]]
    assert used == pytest.approx([0.005 * PACK_CAPACITY_MAH, 0.01 * PACK_CAPACITY_MAH], abs=1)
    assert [x[1] for x in texts] == [codec.MAV_SEVERITY_WARNING] * 2 + \
        [codec.MAV_SEVERITY_CRITICAL]
    states = [m.charge_state for _, m in heard["BATTERY_STATUS"]]
    assert states[0] == codec.MAV_BATTERY_CHARGE_STATE_OK
    assert states[-1] == codec.MAV_BATTERY_CHARGE_STATE_CRITICAL
    assert sorted(set(states)) == [1, 2, 3] and states == sorted(states)     # only down
    print("issue 10 case 7: battery, low 99.5 % / critical 99 % (40 s): "
          + "; ".join(f"{t:.1f} s {x!r}" for t, _, x in texts)
          + f"; BATTERY_STATUS charge_state {states[0]} -> {states[-1]}")


def test_critical_sends_the_vehicle_home_in_rtl(flown):
    sim, heard = flown
    t_rtl = next(t for t, m in heard["STATUSTEXT"] if "RTL" in m.text)
    modes = [(t, m.custom_mode) for t, m in heard["HEARTBEAT"] if m.get_srcComponent() == 1]
    assert {c for t, c in modes if t < t_rtl} == {codec.ARDUPLANE_MODE_GUIDED}
    assert {c for t, c in modes if t > t_rtl} == {codec.ARDUPLANE_MODE_RTL}
    ap = sim.autopilot
    n = ap.targets_ignored + ap.targets_accepted
    assert ap.mode == RTL and ap.last_target_s <= t_rtl           # none taken after it
    assert ap.targets_ignored / n == pytest.approx((40.0 - t_rtl) / 40.0, abs=0.03)
    print(f"issue 10 case 7: battery critical: mode RTL at {t_rtl:.1f} s, HEARTBEAT "
          f"custom_mode {modes[-1][1]} after, targets ignored {ap.targets_ignored} of {n}")


def test_sys_status_says_what_is_there_and_no_fence_breach(flown):
    _, heard = flown
    msgs = [m for _, m in heard["SYS_STATUS"]]
    present = msgs[0].onboard_control_sensors_present
    for bit in (codec.MAV_SYS_STATUS_SENSOR_3D_GYRO, codec.MAV_SYS_STATUS_SENSOR_3D_ACCEL,
                codec.MAV_SYS_STATUS_SENSOR_3D_MAG, codec.MAV_SYS_STATUS_SENSOR_GPS,
                codec.MAV_SYS_STATUS_SENSOR_DIFFERENTIAL_PRESSURE, codec.MAV_SYS_STATUS_AHRS,
                BATTERY):
        assert present & bit
    assert all(m.onboard_control_sensors_present & GEOFENCE == 0
               and m.onboard_control_sensors_enabled & GEOFENCE == 0 for m in msgs)
    assert mavproxy_fence_says(msgs) == []
    # every present sensor healthy, but the battery once it is low (at 99.5 %)
    ok = [m for m in msgs if m.battery_remaining >= 100]
    low = [m for m in msgs if m.battery_remaining < 99]
    assert ok and low
    assert all(m.onboard_control_sensors_health & present == present for m in ok)
    assert all(m.onboard_control_sensors_health & present == present & ~BATTERY for m in low)
    print(f"issue 10 case 7: SYS_STATUS present 0x{present:x}, health when full "
          f"0x{ok[0].onboard_control_sensors_health:x}, when low "
          f"0x{low[-1].onboard_control_sensors_health:x}, fence present/enabled 0, fence "
          f"health {int(all(m.onboard_control_sensors_health & GEOFENCE for m in msgs))}; "
          f"MAVProxy's fence module says {mavproxy_fence_says(msgs)} over {len(msgs)} SYS_STATUS")
