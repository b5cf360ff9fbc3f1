"""The daemon's loop against a scripted vehicle on a duck-typed link (no sockets, fake wall clock):
the command stream, the autopilot profiles, staleness and rejected fields, deterministically."""

from __future__ import annotations

import dataclasses
import logging
import math
from collections import deque

import numpy as np
import pytest

from bridge import codec, detections, fields
from bridge.dialect import fovtrack
from bridge.link import LinkCounters
from guidance.config import config_from_dict
from guidance.cue import CueError
from guidance.daemon import Daemon, DaemonSettings
from guidance.freshness import MaxAges
from guidance.vehicle_state import VehicleState
from sim_vehicle.vehicle import SimWorld

pytestmark = pytest.mark.unit


class FakeLink:
    def __init__(self):
        self.inbox: deque = deque()
        self.sent: list = []
        self.counters = LinkCounters()

    def recv(self, deadline_s):
        return self.inbox.popleft() if self.inbox else None

    def send(self, msg) -> bool:
        self.sent.append(msg)
        return True

    def signing_counters(self):
        return None

    def of_type(self, name):
        return [m for m in self.sent if m.get_type() == name]

    def commands(self, cmd):
        return [m for m in self.of_type("COMMAND_LONG") if m.command == cmd]


def _from(msg, compid=1):
    msg.pack(fovtrack.MAVLink(None, srcSystem=1, srcComponent=compid))   # sets the header
    return msg


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class ScriptedVehicle:
    """Telemetry of a world stepped level at constant speed, 20x faster than the fake wall."""

    def __init__(self, cfg, daemon: Daemon, link: FakeLink, wall: Clock, mode=0, camera=None):
        self.world = SimWorld(cfg, 0)
        self.d, self.link, self.wall = daemon, link, wall
        self.camera = camera or link       # a camera of its own: its frames on its own link
        self.mode = mode
        self.local = True                  # False: GLOBAL_POSITION_INT only
        self.hud = True                    # False: no VFR_HUD (PX4's NaN airspeed is refused)
        o = cfg.origin
        self.origin = fields.GeoOrigin(o.lat_deg, o.lon_deg, o.alt_amsl_m)

    def heartbeat(self):
        return _from(codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING, self.d.profile.autopilot,
                                            codec.MAV_MODE_FLAG_SAFETY_ARMED, self.mode))

    def fly(self, seconds: float):
        w = self.world
        for _ in range(int(round(seconds / w.dt_s))):
            t, u = w.t_s, w.uav
            msgs = []
            if w.tick % 50 == 0:
                msgs.append(self.heartbeat())
            if w.tick % 5 == 0:
                vn, ve = u.speed_m_s * math.cos(u.heading_rad), u.speed_m_s * math.sin(
                    u.heading_rad)
                msgs.append(_from(codec.encode_attitude(t, u.bank_rad, 0.0, u.heading_rad)))
                if self.local:
                    msgs.append(_from(codec.encode_local_position_ned(
                        t, u.north_m, u.east_m, -500.0, vn, ve, 0.0)))
                else:
                    lat, lon, alt = self.origin.to_geodetic(u.north_m, u.east_m, -500.0)
                    msgs.append(_from(codec.encode_global_position_int(
                        t, lat, lon, alt, 500.0, vn, ve, 0.0, None)))
            if w.tick % 12 == 0 and self.hud:                     # ~4 Hz
                msgs.append(_from(codec.encode_vfr_hud(u.speed_m_s, u.speed_m_s,
                                                       math.degrees(u.heading_rad) % 360.0,
                                                       0.5, 800.0, 0.0)))
            if w.frame_due():
                frame, _, seq = w.observe()
                parts = [_from(m, 100) for m in detections.encode_frame(
                    frame, seq, u.north_m, u.east_m, 500.0, u.bank_rad, 0.0, u.heading_rad)]
                if self.camera is self.link:
                    msgs += parts                  # in order with the state, as sim-vehicle's
                else:
                    self.camera.inbox.extend(parts)
            for m in msgs:
                self.link.inbox.append(m)
            while self.link.inbox or self.camera.inbox:
                self.d.step(self.wall())
            self.d.step(self.wall())
            w.advance(0.0, 0.0)
            self.wall.t += w.dt_s / 20.0


def _rig(profile="ardupilot", mode=0, **settings):
    cfg = config_from_dict({"scenario": {"duration_s": 60.0}})
    link, wall = FakeLink(), Clock()
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(profile=profile, **settings),
               wall_clock=wall)
    return d, link, wall, ScriptedVehicle(cfg, d, link, wall, mode)


def test_command_stream_at_10_hz_with_the_profile_mask():
    d, link, wall, v = _rig()
    v.fly(6.0)
    cmds = link.of_type("SET_ATTITUDE_TARGET")
    assert 55 <= len(cmds) <= 61 and d.counters.commands_sent == len(cmds)
    stamps = [c.time_boot_ms for c in cmds]
    assert stamps == sorted(stamps) and all(s % 100 == 0 for s in stamps)   # the 10 Hz grid
    for c in cmds:
        assert c.type_mask == codec.TYPE_MASK_ARDUPLANE and 0.0 <= c.thrust <= 1.0
        roll, pitch, yaw = fields.quat_to_euler(c.q)
        assert pitch == pytest.approx(0.0, abs=1e-7) and yaw == pytest.approx(0.0, abs=1e-7)
    plan = d.plans[0]
    assert plan["t_s"] == 0.0 and plan["frames_per_step"] == 1
    assert codec.decode(cmds[0]).roll_rad == pytest.approx(plan["controls"][0][1], abs=1e-6)
    assert len(d.plans) == 2 and [p["t_s"] for p in d.plans] == [0.0, 4.0]
    assert len(link.of_type("HEARTBEAT")) >= 6                 # 1 Hz of vehicle time


def test_without_local_position_the_global_one_is_used_after_a_grace(caplog):
    d, link, wall, v = _rig(mode=codec.ARDUPLANE_MODE_GUIDED)
    v.local = False
    v.fly(4.5)
    # LOCAL_POSITION_NED gets 3 s to start; the mission clock starts with the first position
    assert [p["t_s"] for p in d.plans] == [3.0] and d.vehicle.source == "global"
    plan_uav = np.array(d.plans[0]["uav"])
    u = v.world.scenario.uav
    assert np.hypot(*(plan_uav[:2] - [u.north_m + 60.0 * math.cos(u.heading_rad),
                                      u.east_m + 60.0 * math.sin(u.heading_rad)])) < 0.05
    assert plan_uav[2] == pytest.approx(20.0, abs=0.02)       # cm/s on the wire
    said = [r for r in caplog.records if "no LOCAL_POSITION_NED" in r.getMessage()]
    assert len(said) == 1 and "the configured origin" in said[0].getMessage()


def test_ardupilot_asks_for_guided_and_never_fights_the_pilot():
    d, link, wall, v = _rig(mode=0)                             # MANUAL
    v.fly(3.0)
    asks = link.commands(codec.MAV_CMD_DO_SET_MODE)
    assert len(asks) == 2 and (asks[0].param1, asks[0].param2) == (1, 15)   # t = 0 and 2 s
    assert not link.commands(codec.MAV_CMD_GUIDED_CHANGE_SPEED)   # refused outside GUIDED
    v.mode = codec.ARDUPLANE_MODE_GUIDED
    v.fly(2.0)
    speeds = link.commands(codec.MAV_CMD_GUIDED_CHANGE_SPEED)
    (alt,) = link.of_type("COMMAND_INT")
    assert alt.command == codec.MAV_CMD_GUIDED_CHANGE_ALTITUDE and alt.z == 500.0
    assert alt.frame == codec.MAV_FRAME_GLOBAL_RELATIVE_ALT
    v.mode = codec.ARDUPLANE_MODE_LOITER                        # the pilot takes over
    v.fly(0.1)
    n_cmd = len(link.of_type("SET_ATTITUDE_TARGET"))
    v.fly(6.0)
    assert len(link.commands(codec.MAV_CMD_DO_SET_MODE)) == 2    # never asked again
    assert len(link.of_type("SET_ATTITUDE_TARGET")) == n_cmd     # and nothing flown
    assert d.handover.state == "pilot" and d.handover.exits == 1
    v.mode = codec.ARDUPLANE_MODE_GUIDED                        # the pilot gives it back
    v.fly(1.5)
    assert len(link.of_type("SET_ATTITUDE_TARGET")) > n_cmd
    assert len(link.of_type("COMMAND_INT")) == 2                # the height said again
    assert len(link.commands(codec.MAV_CMD_GUIDED_CHANGE_SPEED)) > len(speeds)
    speeds = link.commands(codec.MAV_CMD_GUIDED_CHANGE_SPEED)
    assert speeds and all(16.0 <= s.param2 <= 25.0 and s.param1 == 0 and s.param3 > 0
                          for s in speeds)
    for c in link.of_type("SET_ATTITUDE_TARGET"):                # roll only: TECS has the rest
        assert c.type_mask == 198 and c.thrust == 0.0
    rates = link.commands(codec.MAV_CMD_SET_MESSAGE_INTERVAL)
    assert sorted(int(r.param1) for r in rates) == sorted(
        codec.MSG_ID[n] for n in ("ATTITUDE", "GLOBAL_POSITION_INT", "LOCAL_POSITION_NED",
                                  "VFR_HUD", "SYS_STATUS", "BATTERY_STATUS", "SYSTEM_TIME",
                                  "WIND"))                 # issue 11: the vehicle's wind
    assert {r.param2 for r in rates if r.param1 == codec.MSG_ID["ATTITUDE"]} == {50_000.0}
    asked = {int(r.param1) for r in link.commands(codec.MAV_CMD_REQUEST_MESSAGE)}
    assert asked == {codec.MSG_ID["GPS_GLOBAL_ORIGIN"], codec.MSG_ID["HOME_POSITION"]}


def test_with_no_set_mode_it_waits_for_the_pilot():
    cfg = config_from_dict({"scenario": {"duration_s": 60.0}})
    link, wall = FakeLink(), Clock()
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(set_mode=False),
               wall_clock=wall)
    v = ScriptedVehicle(cfg, d, link, wall, 0)
    v.fly(5.0)
    assert not link.commands(codec.MAV_CMD_DO_SET_MODE)
    assert not link.of_type("SET_ATTITUDE_TARGET") and d.plans      # plans, flies nothing
    v.mode = codec.ARDUPLANE_MODE_GUIDED
    v.fly(1.0)
    assert link.of_type("SET_ATTITUDE_TARGET") and not link.commands(codec.MAV_CMD_DO_SET_MODE)


def test_px4_streams_a_second_before_asking_for_offboard():
    d, link, wall, v = _rig(profile="px4", mode=0)
    v.fly(0.9)
    assert not link.commands(codec.MAV_CMD_DO_SET_MODE)
    assert link.of_type("SET_ATTITUDE_TARGET")[0].type_mask == codec.TYPE_MASK_PX4
    v.fly(0.5)
    (ask,) = link.commands(codec.MAV_CMD_DO_SET_MODE)
    assert (ask.param1, ask.param2) == (1, 6)
    assert not link.commands(codec.MAV_CMD_GUIDED_CHANGE_SPEED)
    assert not link.of_type("COMMAND_INT")
    # pitch and thrust are the daemon's own loops: at the commanded speed and height (the
    # scripted vehicle flies 20 m/s at 500 m) the thrust is near trim; slower, more thrust
    first = link.of_type("SET_ATTITUDE_TARGET")[-1]
    v.world.uav = dataclasses.replace(v.world.uav, speed_m_s=16.5)
    v.fly(3.0)
    slow = link.of_type("SET_ATTITUDE_TARGET")[-1]
    assert 0.0 < first.thrust < 1.0 and slow.thrust > first.thrust
    for c in link.of_type("SET_ATTITUDE_TARGET"):
        pitch = fields.quat_to_euler(c.q)[1]
        assert abs(pitch) <= math.radians(20.0) + 1e-6


def test_stale_telemetry_stops_commands_and_heartbeats_go_on():
    d, link, wall, v = _rig(mode=codec.ARDUPLANE_MODE_GUIDED)
    v.fly(2.0)
    n_cmd, n_hb = len(link.of_type("SET_ATTITUDE_TARGET")), len(link.of_type("HEARTBEAT"))
    for _ in range(40):                                       # 4 s of wall time, silence
        wall.t += 0.1
        d.step(wall())
    assert d.counters.stale_events == 1 and not d.silence.fresh
    assert len(link.of_type("SET_ATTITUDE_TARGET")) == n_cmd
    assert len(link.of_type("HEARTBEAT")) >= n_hb + 3         # 1 Hz of wall time now
    v.fly(1.0)
    assert len(link.of_type("SET_ATTITUDE_TARGET")) > n_cmd
    assert [e["event"] for e in d.events] == ["in_control", "telemetry lost", "telemetry back"]


def test_bad_fields_are_counted_and_do_not_move_the_clock():
    d, link, wall, v = _rig(mode=codec.ARDUPLANE_MODE_GUIDED)
    v.fly(1.0)
    now = d.clock.now_s
    nan = float("nan")
    bad = [fovtrack.MAVLink_attitude_message(900_000, nan, 0, 0, 0, 0, 0),
           fovtrack.MAVLink_local_position_ned_message(900_000, 0, 0, 0, 500.0, 0, 0),
           fovtrack.MAVLink_global_position_int_message(900_000, 2_000_000_000, 0, 0, 0, 0,
                                                        0, 0, 0)]
    for m in bad:
        link.inbox.append(_from(m))
        d.step(wall())
    assert d.clock.now_s == now
    assert d.counters.rejected_fields == {"ATTITUDE": 1, "LOCAL_POSITION_NED": 1,
                                          "GLOBAL_POSITION_INT": 1}
    v.fly(1.0)
    assert np.isfinite(d.ctl.estimate(d.clock.now_s)[0]).all()


@pytest.mark.parametrize("lead_s", [0.0, 0.6, 1.3])
def test_bank_lead_commands_each_planned_bank_that_much_early(lead_s):
    d, link, wall, v = _rig(mode=codec.ARDUPLANE_MODE_GUIDED, bank_lead_s=lead_s)
    v.fly(3.9)                                                   # within the first plan
    (plan,) = d.plans
    cmds = link.of_type("SET_ATTITUDE_TARGET")
    assert len(cmds) >= 35
    for c in cmds:
        t = c.time_boot_ms / 1000.0 - plan["t_s"] + lead_s
        k = min(int(math.floor(t / 2.0 + 1e-9)), len(plan["controls"]) - 1)
        assert codec.decode(c).roll_rad == pytest.approx(plan["controls"][k][1], abs=1e-6)
    if lead_s > 0:           # the plan's reversals really are moved: some ticks differ
        assert any(codec.decode(c).roll_rad != pytest.approx(
            plan["controls"][int(c.time_boot_ms / 2000.0)][1], abs=1e-6) for c in cmds)


class TickingClock(Clock):
    """A wall clock that moves 0.1 ms at every reading: planning takes wall (so vehicle) time."""

    def __call__(self):
        self.t += 1e-4
        return self.t


@pytest.mark.parametrize("deadline_s,late", [(0.001, True), (0.5, False)])
def test_a_plan_is_late_by_the_configured_deadline(deadline_s, late):
    cfg = config_from_dict({"scenario": {"duration_s": 60.0},
                            "daemon": {"plan_deadline_s": deadline_s}})
    link, wall = FakeLink(), TickingClock()
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(), wall_clock=wall)
    ScriptedVehicle(cfg, d, link, wall).fly(10.0)
    d._finish_latencies(final=True)
    assert len(d.plans) == 3
    assert all(0.005 < p["latency_s"] < 0.1 for p in d.plans)       # 10-20 ms of vehicle time
    assert [p["missed"] for p in d.plans] == [late] * 3
    s = d.summary()
    assert s["plan_deadline_s"] == deadline_s and s["deadline_misses"] == 3 * late


def test_held_for_the_cue_it_reads_the_vehicle_and_flies_nothing_then_starts_at_release():
    cfg = config_from_dict({"scenario": {"duration_s": 60.0}})
    link, wall = FakeLink(), Clock()
    world_prior = SimWorld(cfg, 0).prior()
    d = Daemon(link, cfg, world_prior, DaemonSettings(), wall_clock=wall, hold=True)
    v = ScriptedVehicle(cfg, d, link, wall, codec.ARDUPLANE_MODE_GUIDED)
    v.fly(5.0)                                   # the cue has not come: listen, fly nothing
    assert not d.ctl.started and not d.plans and not link.of_type("SET_ATTITUDE_TARGET")
    assert not link.commands(codec.MAV_CMD_DO_SET_MODE)
    assert d.vehicle.latest is not None and d.clock.now_s == pytest.approx(5.0, abs=0.1)
    assert len(link.of_type("HEARTBEAT")) >= 5                    # still heard as a peer
    assert link.commands(codec.MAV_CMD_SET_MESSAGE_INTERVAL)      # streams asked for at once
    d.release(world_prior)
    v.fly(4.5)
    assert d.ctl.started and d.plans and d.plans[0]["t_s"] == pytest.approx(5.0, abs=0.1)
    assert link.of_type("SET_ATTITUDE_TARGET")
    with pytest.raises(CueError, match="target"):                 # a cue of the wrong size
        d.release(SimWorld(config_from_dict({"scenario": {"n_targets": 2}}), 0).prior())


def test_px4_without_airspeed_keeps_its_setpoints_on_the_ground_speed(caplog):
    caplog.set_level(logging.INFO, logger="guidance")
    d, link, wall, v = _rig(profile="px4", mode=codec.PX4_MAIN_MODE_OFFBOARD << 16)
    v.fly(6.0)
    assert d.handover.commanding
    v.hud = False                          # PX4 failed its airspeed sensor: NaN, refused
    n0 = len(link.of_type("SET_ATTITUDE_TARGET"))
    v.fly(5.0)
    sent = link.of_type("SET_ATTITUDE_TARGET")[n0:]
    assert len(sent) >= 45                 # the 10 Hz stream goes on: OFFBOARD is kept
    assert all(0.0 < c.thrust <= 1.0 for c in sent)
    said = [r.getMessage() for r in caplog.records if "ground speed" in r.getMessage()]
    assert len(said) == 1, said


def test_the_speed_loop_on_the_ground_speed_is_said_once_as_a_warning():
    """PX4 SIH, 280 s into a mission: VFR_HUD's airspeed NaN (refused) while the freshness
    rule had not yet called the airspeed stale; the note was a bare string, and the daemon's
    log call on it raised (AttributeError: 'str' object has no attribute 'warning')."""
    cfg = config_from_dict({})
    v = VehicleState(fields.GeoOrigin(39.0, -84.0, 300.0), MaxAges.from_config(cfg.daemon))
    v.feed("LOCAL_POSITION_NED", codec.decode(_from(codec.encode_local_position_ned(
        10.0, 0.0, 0.0, -500.0, 15.0, 0.0, 0.0))), 10.0)
    assert v.airspeed_or_ground_m_s(10.2) == pytest.approx(15.0)
    assert v.airspeed_or_ground_m_s(10.3) == pytest.approx(15.0)
    assert len(v.notes) == 1 and v.notes[0].warning and "ground speed" in v.notes[0]


@pytest.mark.parametrize("camera_apart", [False, True])
def test_with_a_camera_of_its_own_the_mission_starts_on_its_frame_grid(camera_apart):
    """Released at 5.3 s between two frames (at 4 and 6 s): on the vehicle's link the mission
    starts at the next position, as before; with a camera link of its own it starts at the
    camera's next frame, 6 s, and every plan instant is a frame instant (the planner's frame
    k+1 is the one at the end of step k: on ArduPlane SITL the frames came 0.44 s into each
    step, in the next bank)."""
    cfg = config_from_dict({"scenario": {"duration_s": 60.0}})
    link, camera, wall = FakeLink(), FakeLink(), Clock()
    prior = SimWorld(cfg, 0).prior()
    d = Daemon(link, cfg, prior, DaemonSettings(), wall_clock=wall, hold=True)
    if camera_apart:
        d.camera_link = camera             # as the command line does, once the daemon is made
    v = ScriptedVehicle(cfg, d, link, wall, codec.ARDUPLANE_MODE_GUIDED,
                        camera=camera if camera_apart else None)
    v.fly(5.3)
    d.release(prior)
    v.fly(13.0)
    starts = [p["t_s"] for p in d.plans]
    if camera_apart:
        assert starts[0] == pytest.approx(6.0, abs=1e-6)
        assert all(abs(t / 2.0 - round(t / 2.0)) < 1e-6 for t in starts), starts
    else:
        assert 5.1 < starts[0] < 5.45 and abs(starts[0] - 6.0) > 0.5   # its position's time
    assert len(starts) >= 3 and d.counters.frames >= 5


def test_with_a_camera_that_sends_nothing_the_mission_starts_two_periods_late(caplog):
    cfg = config_from_dict({"scenario": {"duration_s": 60.0}})
    link, camera, wall = FakeLink(), FakeLink(), Clock()
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(), wall_clock=wall,
               camera_link=camera)
    dead = FakeLink()
    dead.inbox = deque(maxlen=0)                     # the camera's frames go nowhere
    v = ScriptedVehicle(cfg, d, link, wall, codec.ARDUPLANE_MODE_GUIDED, camera=dead)
    with caplog.at_level(logging.INFO, logger="guidance"):
        v.fly(10.0)
    assert d.plans and 4.0 < d.plans[0]["t_s"] <= 4.2         # 2 frame periods after 0
    assert "no camera frame 4 s after the first position" in caplog.text

