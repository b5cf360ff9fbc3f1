"""A hostile world, case 1: stale position (issue 10).

Before: a ground station on sim-vehicle's ``--out`` that stopped LOCAL_POSITION_NED and ATTITUDE
on its own link (MAV_CMD_SET_MESSAGE_INTERVAL with -1) stopped them on the daemon's link too,
and the daemon planned from its last local sample, extrapolated: in the 80 s mission below
(the GCS at 20 s) its plans' UAV state was 692 m and up to 173 deg off the vehicle's by the end,
while GLOBAL_POSITION_INT arrived at 10 Hz and no plan was late.

Now sim-vehicle's rates are per link (``sim_vehicle.streams.StreamRates``), and the daemon holds
the freshness rule (``guidance.freshness``): a stale LOCAL_POSITION_NED gives way to
GLOBAL_POSITION_INT, a stale ATTITUDE or camera is said and counted, and with no fresh position
the daemon stops commanding until it has one again. Scenarios in process
(``tests/loopback_sitl.py``); the pure rule against hand-worked sequences.
"""

from __future__ import annotations

import math

import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import measured_mission

from bridge import codec
from bridge.dialect import fovtrack
from bridge.fields import GeoOrigin
from guidance.config import ConfigError, with_overrides
from guidance.freshness import Freshness, MaxAges
from guidance.vehicle_state import VehicleState

SPEEDUP = 20.0
LOCAL, ATT, GLOBAL = "LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT"
ORIGIN = GeoOrigin(39.0, -84.0, 300.0)


# ---- the rule alone -------------------------------------------------------------------------
@pytest.mark.unit
def test_an_input_goes_stale_past_its_limit_said_once_each_way():
    f = Freshness(MaxAges(position_s=1.0, attitude_s=0.5))
    assert f.check(0.0) == []                                  # never heard: not stale
    f.heard("attitude", 0.0)
    f.heard("local_position", 0.0)
    assert f.check(0.5) == [] and f.fresh("attitude", 0.5)     # at the limit: fresh
    [c] = f.check(0.55)
    assert (c.name, c.stale, c.age_s) == ("attitude", True, pytest.approx(0.55))
    assert f.check(0.6) == []                                  # said once
    [c] = f.check(1.05)
    assert (c.name, c.stale) == ("local_position", True)
    f.heard("attitude", 1.1)
    [c] = f.check(1.1)
    assert (c.name, c.stale) == ("attitude", False)
    assert f.went_stale["attitude"] == 1 and f.went_stale["local_position"] == 1
    assert f.snapshot()["stale_now"] == ["local_position"]


@pytest.mark.unit
def test_a_silence_of_every_stream_is_not_one_input_going_stale():
    f = Freshness()
    f.heard("local_position", 10.0)
    assert f.check(10.0) == []
    # the next check comes 5 s of vehicle time later (a blackout; the first stamp after it):
    # every input gets its limit again from there
    assert f.check(15.0) == [] and f.check(15.9) == []
    [c] = f.check(16.1)
    assert (c.name, c.stale, c.age_s) == ("local_position", True, pytest.approx(6.1))


def _lpn(n, e, vn=20.0, ve=0.0):
    return codec.LocalPosition(0.0, n, e, -500.0, vn, ve, 0.0)


def _gpi(n, e, vn=20.0, ve=0.0, origin=ORIGIN):
    lat, lon, alt = origin.to_geodetic(n, e, -500.0)
    return codec.GlobalPosition(0.0, lat, lon, alt, 500.0, vn, ve, 0.0, None)


@pytest.mark.unit
def test_stale_local_gives_way_to_global_about_home_and_comes_back():
    s = VehicleState(GeoOrigin(0.0, 0.0, 0.0))           # configured: not the vehicle's
    s.on_home(codec.HomePosition(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_amsl_m,
                                 0.0, 0.0, 0.0))
    for i in range(11):                                  # both at 10 Hz for 1 s
        t = 0.1 * i
        s.on_local(t, _lpn(2.0 * i, 0.0))
        s.on_global(t, _gpi(2.0 * i + 0.5, 0.0))         # 0.5 m off: which one is used shows
    assert s.source == "local" and s.sample_at(1.0).north_m == 20.0
    for i in range(11, 40):                              # local stops after 1.0 s
        s.on_global(0.1 * i, _gpi(2.0 * i + 0.5, 0.0))
        s.check(0.1 * i)
    assert s.source == "global" and not s.position_lost
    assert s.sample_at(3.9).north_m == pytest.approx(78.5, abs=0.02)   # about home
    said = [n for n in s.notes if "GLOBAL_POSITION_INT about HOME_POSITION" in n]
    assert len(said) == 1 and said[0].warning and "LOCAL_POSITION_NED is 1.1 s old" in said[0]
    assert s.freshness.went_stale["local_position"] == 1
    s.on_local(4.0, _lpn(80.0, 0.0))                     # back: local again, at once
    assert s.source == "local" and s.sample_at(4.0).north_m == 80.0
    assert "LOCAL_POSITION_NED again" in s.notes[-1]


@pytest.mark.unit
def test_no_fresh_position_is_lost_counted_and_never_extrapolated():
    s = VehicleState(ORIGIN)
    s.on_local(0.0, _lpn(0.0, 0.0))
    s.on_attitude(0.0, codec.Attitude(0.0, 0.3, 0.0, 0.0, 0.0, 0.0, 0.0))
    s.check(0.5)
    assert s.sample_at(0.5).t_s == 0.0 and s.roll_rad(0.5) == 0.3
    assert s.sample_at(1.01) is None                     # before: the 0 s sample, for ever
    s.check(1.01)
    assert s.position_lost and s.source is None and s.roll_rad(1.01) is None
    assert s.freshness.went_stale["position"] == 1 and s.freshness.went_stale["attitude"] == 1
    lines = [n for n in s.notes if n.warning]
    assert len(lines) == 2 and "no fresh position" in lines[1] and "ATTITUDE is" in lines[0]
    s.check(1.2)
    assert len([n for n in s.notes if n.warning]) == 2    # said once


@pytest.mark.unit
def test_a_camera_frame_older_than_its_limit_is_not_used():
    s = VehicleState(ORIGIN, MaxAges(camera_s=6.0))
    assert s.take_frame(10.0, 16.0) and s.freshness.last_s("camera") == 10.0
    assert not s.take_frame(9.0, 16.5) and s.old_frames == 1
    s.check(16.5)
    assert s.freshness.went_stale["camera"] == 1 and "tracks are predicted" in s.notes[-1]


@pytest.mark.unit
def test_the_limits_are_config_keys_in_vehicle_seconds():
    cfg = with_overrides(measured_mission(), {"daemon.position_max_age_s": 2.5,
                                            "daemon.camera_max_age_s": 10.0})
    assert MaxAges.from_config(cfg.daemon) == MaxAges(position_s=2.5, camera_s=10.0)
    with pytest.raises(ConfigError, match=r"daemon.attitude_max_age_s: must be > 0"):
        with_overrides(measured_mission(), {"daemon.attitude_max_age_s": 0.0})


# ---- in process: the sim, a ground station, the daemon --------------------------------------
def _cfg(duration_s):
    return with_overrides(measured_mission(), {"scenario.duration_s": duration_s,
                                             "scenario.n_targets": 1})


def _stop(name: str, rate_hz=None) -> bytes:
    """A ground station's SET_MESSAGE_INTERVAL (None: stop; 0: the default rate), packed."""
    msg = codec.encode_set_message_interval(1, 1, codec.MSG_ID[name], rate_hz)
    return bytes(msg.pack(fovtrack.MAVLink(None, srcSystem=255, srcComponent=190)))


def _errors(sim: dict, daemon: dict) -> list[tuple[float, float, float]]:
    """(t_s, position error m, heading error deg) of each plan's UAV state against the sim's."""
    truth = {round(s["t_s"], 3): s["uav"] for s in sim["steps"]}
    out = []
    for p in daemon["plans"]:
        n, e, _, h = p["uav"]
        tn, te, _, th, _ = truth[round(p["t_s"], 3)]
        out.append((p["t_s"], math.hypot(n - tn, e - te),
                    abs((math.degrees(h - th) + 180.0) % 360.0 - 180.0)))
    return out


def _fly(cfg, actions=(), each_wait=()) -> LoopbackSitl:
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP, watch=True) as rig:
        for t_s, fn in actions:
            rig.at(t_s, fn)
        rig.each_wait.extend(each_wait)
        rig.fly()
    return rig


@pytest.mark.scenario
def test_a_ground_station_on_out_stopping_streams_leaves_the_daemon_alone():
    """The issue's case: the GCS on ``--out`` turns LOCAL_POSITION_NED and ATTITUDE off at 20 s.
    Before: 692 m off by the end of the 80 s. Now the daemon flies as with no GCS at all."""
    cfg = _cfg(80.0)

    def gcs_stops(rig):
        for name in (LOCAL, ATT):
            rig.watcher.send(codec.encode_set_message_interval(1, 1, codec.MSG_ID[name], None))

    clean = _fly(cfg)
    rig = _fly(cfg, [(20.0, gcs_stops)])
    sim, daemon = rig.sim_record(), rig.daemon_record()
    assert sim["summary"]["commands"]["511"] == clean.sim_record()["summary"]["commands"]["511"] + 2
    assert daemon["plans"] == clean.daemon_record()["plans"]             # the same flight
    assert max(err for _, err, _ in _errors(sim, daemon)) < 0.01
    assert daemon["summary"]["freshness"]["went_stale"] == dict.fromkeys(
        ("local_position", "global_position", "attitude", "airspeed", "camera", "position"), 0)
    assert daemon["summary"]["deadline_misses"] == 0
    print(f"issue 10 case 1: GCS on --out stops {LOCAL}+{ATT} at 20 s of 80 s: "
          f"{len(daemon['plans'])} plans, max UAV-state error "
          f"{max(e for _, e, _ in _errors(sim, daemon)):.3f} m / "
          f"{max(h for _, _, h in _errors(sim, daemon)):.3f} deg, inputs gone stale "
          f"{sum(daemon['summary']['freshness']['went_stale'].values())}, late plans "
          f"{daemon['summary']['deadline_misses']}, plans == the no-GCS run's")


@pytest.mark.scenario
def test_stale_local_position_and_attitude_on_the_daemons_own_link():
    """Another GCS on the daemon's own link (sharing its port) stops LOCAL_POSITION_NED and
    ATTITUDE at 20 s, and the camera is cut from 20 s to 30 s: GLOBAL_POSITION_INT takes over
    (said once, counted), the roll and the camera are said stale once and counted, and every
    plan is on time and from the vehicle's true state. Before: the plans were 447 m and up to
    138 deg off by 56 s, no plan late, nothing said."""
    cfg = _cfg(60.0)

    def other_gcs_stops(rig):
        for name in (LOCAL, ATT):
            rig.vehicle_links[0].inbox.put(_stop(name))

    def camera(cut: bool):
        def act(rig):                      # the camera's link to the daemon cut, or joined
            cam, d = rig.vehicle_links[1], rig.daemon_link
            if cut:
                cam.peers.remove(d)
                d.peers.remove(cam)
            else:
                rig.net.join(cam, d)
        return act

    rig = _fly(cfg, [(20.0, other_gcs_stops), (20.0, camera(True)), (30.0, camera(False))])
    sim, daemon = rig.sim_record(), rig.daemon_record()
    errors = _errors(sim, daemon)
    assert len(errors) == 15 and daemon["summary"]["deadline_misses"] == 0
    assert max(err for _, err, _ in errors) < 0.5                   # before: 447 m at 56 s
    assert max(dh for _, _, dh in errors) < 1.0
    f = daemon["summary"]["freshness"]
    assert f["went_stale"] == {"local_position": 1, "global_position": 0, "attitude": 1,
                               "airspeed": 0, "camera": 1, "position": 0}
    assert f["stale_now"] == ["local_position", "attitude"]
    assert daemon["summary"]["position_source"] == "global"
    text = rig.text("guidance")
    assert text.count("LOCAL_POSITION_NED is 1.") == 1               # said once, at 21 s
    assert text.count("GLOBAL_POSITION_INT about HOME_POSITION") == 1
    assert text.count("ATTITUDE is") == 1 and text.count("tracks are predicted") == 1
    assert text.count("camera frame again") == 1 and "stopped commanding" not in text
    assert sim["summary"]["loiter_entries"] == 0                     # commanded throughout
    print(f"issue 10 case 1: {LOCAL}+{ATT} stopped on the daemon's own link at 20 s, camera "
          f"cut 20-30 s (60 s): {len(errors)} plans, max UAV-state error "
          f"{max(e for _, e, _ in errors):.3f} m / {max(h for _, _, h in errors):.3f} deg, "
          f"went stale {f['went_stale']}, position from {daemon['summary']['position_source']}, "
          f"late plans {daemon['summary']['deadline_misses']}")


@pytest.mark.scenario
def test_no_fresh_position_stops_commanding_until_a_plan_from_a_fresh_one():
    """Every position stream off on the daemon's link from 20 s to 32 s: the daemon stops
    commanding 1 s after the last sample (the sim loiters after its 3 s), and commands again
    from the first plan made from a fresh position, the one of 32 s. Before: it flew the 20 s
    plan on (107 setpoints taken while no position came, no loiter), and planned at 24 and
    28 s from the 19.9 s sample extrapolated (29 m and 83 deg off at 28 s)."""
    cfg = _cfg(52.0)
    accepted: list[tuple[float, int]] = []

    def stop(rig):
        for name in (LOCAL, GLOBAL):
            rig.vehicle_links[0].inbox.put(_stop(name))

    def restore(rig):
        for name in (LOCAL, GLOBAL):
            rig.vehicle_links[0].inbox.put(_stop(name, 0))

    def watch(rig):
        if rig.sim is not None:
            accepted.append((rig.vehicle_t_s, rig.sim.autopilot.targets_accepted))

    rig = _fly(cfg, [(20.0, stop), (32.0, restore)], [watch])
    sim, daemon = rig.sim_record(), rig.daemon_record()
    got = lambda t0, t1: max(n for t, n in accepted if t <= t1) - \
        max(n for t, n in accepted if t <= t0)                      # noqa: E731
    assert got(21.3, 32.0) == 0                                     # none while stale
    plans = [p["t_s"] for p in daemon["plans"]]
    assert plans == [0.0, 4.0, 8.0, 12.0, 16.0, 20.0, 32.0, 36.0, 40.0, 44.0, 48.0]
    assert got(32.0, 33.0) >= 9                                     # from the 32 s plan on
    assert max(err for _, err, _ in _errors(sim, daemon)) < 0.5
    s = daemon["summary"]
    assert s["freshness"]["went_stale"]["position"] == 1 and s["skipped_plans"] >= 2
    events = [e["event"] for e in daemon["events"] if e["event"].startswith("position")]
    assert events == ["position stale", "position fresh"]
    assert sim["summary"]["loiter_entries"] == 1
    assert rig.text("guidance").count("no fresh position") == 1
    print(f"issue 10 case 1: every position stream off 20-32 s (52 s): setpoints taken while "
          f"stale {got(21.3, 32.0)}, plans at {plans} s, skipped plans {s['skipped_plans']}, max "
          f"UAV-state error {max(e for _, e, _ in _errors(sim, daemon)):.3f} m, sim loiter "
          f"entries {sim['summary']['loiter_entries']}")


@pytest.mark.unit
def test_global_after_a_reboot_that_lost_local_is_said_without_an_age():
    """Found by the soak: after a reboot (``clear``) LOCAL_POSITION_NED had been seen but not
    since, and the note on switching to GLOBAL_POSITION_INT took the age of a time that was
    None: a TypeError that stopped the daemon."""
    s = VehicleState(ORIGIN)
    s.on_home(codec.HomePosition(ORIGIN.lat_deg, ORIGIN.lon_deg, ORIGIN.alt_amsl_m,
                                 0.0, 0.0, 0.0))
    for i in range(11):
        s.on_local(0.1 * i, _lpn(2.0 * i, 0.0))
    s.clear()                                             # the vehicle rebooted
    for i in range(40):
        s.on_global(0.1 * i, _gpi(2.0 * i, 0.0))
        s.check(0.1 * i)
    assert s.source == "global"
    said = [n for n in s.notes if "GLOBAL_POSITION_INT about" in n]
    assert len(said) == 1 and "no LOCAL_POSITION_NED since the reboot" in said[0]
