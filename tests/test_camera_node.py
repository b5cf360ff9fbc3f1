"""The camera node: footprint at any attitude, the pose camera, pose samples, the frame grid,
and the node over loopback (in-process against a fake vehicle, and against ``sim-vehicle``).

Oracles: the projective visibility test ``in_fov`` by brute force for the footprint; the
bundled sim's ``Camera`` bit for bit at pitch 0; closed-form trajectories for the pose
interpolation; the sim-vehicle's own truth record for the end-to-end run.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

from bridge import codec, detections
from bridge.dialect import fovtrack
from bridge.link import Link, free_udp_port
from guidance.config import config_from_dict
from guidance.cue import Prior
from guidance.models.camera import footprint_corners_ned_m, in_fov, points_in_quad
from guidance.models.measurement import measurement_cov
from sim_vehicle.camera_node import CameraNode, main
from sim_vehicle.camera_pose import (
    CameraCore,
    CameraPose,
    NoFootprint,
    PoseCamera,
    SampleBuffer,
    footprint_corners_rpy,
)
from sim_vehicle.world import Camera, UavState, make_scenario
from tests.sitl_support import LOCALHOST, REPO, WaitTimeout, env

TAN_W, TAN_H = 5.0 / (2 * 5.3), 3.0 / (2 * 5.3)     # the SPEC's camera


# ---- footprint at any attitude ------------------------------------------------------------
ATTITUDES = [  # (height, roll, pitch, yaw) in m and deg
    (500.0, 0.0, 0.0, 0.0), (200.0, 25.0, 0.0, 70.0), (300.0, 0.0, 12.0, -30.0),
    (300.0, -20.0, -8.0, 135.0), (1000.0, 30.0, 10.0, 179.0), (150.0, 5.0, 25.0, -100.0),
]


def _edge_distance(p: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """(n,) distance of points (n, 2) to the nearest edge of a quad (4, 2)."""
    d = np.full(len(p), np.inf)
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        ab = b - a
        s = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(p - (a + s[:, None] * ab), axis=1))
    return d


@pytest.mark.unit
@pytest.mark.parametrize("h,roll,pitch,yaw", ATTITUDES)
def test_footprint_is_the_in_fov_region_by_brute_force(h, roll, pitch, yaw):
    r, p, y = math.radians(roll), math.radians(pitch), math.radians(yaw)
    n0, e0 = 120.0, -40.0
    quad = footprint_corners_rpy(n0, e0, h, r, p, y, TAN_W, TAN_H)
    lo, hi = quad.min(axis=0) - 50.0, quad.max(axis=0) + 50.0
    g = np.stack(np.meshgrid(np.linspace(lo[0], hi[0], 151), np.linspace(lo[1], hi[1], 151)),
                 axis=-1).reshape(-1, 2)
    vis = np.array([in_fov(q[0] - n0, q[1] - e0, h, r, p, y, TAN_W, TAN_H) for q in g])
    inside = points_in_quad(g, quad)
    assert vis.sum() > 1000                              # the grid resolves the footprint
    wrong = vis != inside
    # disagreements only where the grid straddles the boundary (float rounding at the edge)
    assert np.all(_edge_distance(g[wrong], quad) < 1e-6 * h), _edge_distance(g[wrong], quad)
    # each corner is on the frustum's edge: just inside is seen, just outside is not
    c = quad.mean(axis=0)
    for corner in quad:
        for f, seen in ((0.999, True), (1.001, False)):
            q = c + f * (corner - c)
            assert in_fov(q[0] - n0, q[1] - e0, h, r, p, y, TAN_W, TAN_H) == seen


@pytest.mark.unit
@pytest.mark.parametrize("h,roll,pitch,yaw", [a for a in ATTITUDES if a[2] == 0.0])
def test_footprint_at_pitch_zero_is_the_shared_model(h, roll, pitch, yaw):
    r, y = math.radians(roll), math.radians(yaw)
    shared = footprint_corners_ned_m(10.0, 20.0, h, r, y, TAN_W, TAN_H)
    np.testing.assert_array_equal(footprint_corners_rpy(10.0, 20.0, h, r, 0.0, y, TAN_W, TAN_H),
                                  shared)
    # the general projection (a pitch too small to matter) agrees with the shared one
    np.testing.assert_allclose(footprint_corners_rpy(10.0, 20.0, h, r, 1e-12, y, TAN_W, TAN_H),
                               shared, atol=1e-9)


@pytest.mark.unit
def test_no_footprint_past_the_horizon_or_on_the_ground():
    with pytest.raises(NoFootprint):
        footprint_corners_rpy(0, 0, 300.0, math.radians(60), math.radians(20), 0, TAN_W, TAN_H)
    with pytest.raises(NoFootprint):
        footprint_corners_rpy(0, 0, 0.0, 0.0, 0.0, 0.0, TAN_W, TAN_H)


# ---- the pose camera is the sim's camera at pitch 0 ---------------------------------------
@pytest.mark.unit
def test_pose_camera_at_level_pitch_is_the_sim_camera_bit_for_bit():
    cfg = config_from_dict({"scenario": {"n_targets": 3, "altitude_m": 200.0},
                            "camera": {"p_detect": 0.8, "clutter_per_frame": 1.5}})
    old, new = Camera(cfg), PoseCamera(cfg)
    ra, rb = np.random.default_rng(11), np.random.default_rng(11)
    poses = np.random.default_rng(5)
    seen = 0
    for k in range(60):
        n, e = poses.uniform(-100, 100, 2)
        bank, heading = poses.uniform(-0.5, 0.5), poses.uniform(-math.pi, math.pi)
        targets = np.hstack([np.array([n, e]) + poses.uniform(-120, 120, (3, 2)),
                             poses.uniform(-10, 10, (3, 2))])
        fa, da = old.observe(UavState(n, e, 20.0, heading, bank), targets, 2.0 * k, ra)
        fb, db = new.observe(CameraPose(2.0 * k, n, e, 200.0, bank, 0.0, heading), targets,
                             2.0 * k, rb)
        np.testing.assert_array_equal(da, db)
        np.testing.assert_array_equal(fa.positions_ne_m, fb.positions_ne_m)
        np.testing.assert_array_equal(fa.covs_ne_m2, fb.covs_ne_m2)
        np.testing.assert_array_equal(fa.footprint_ne_m, fb.footprint_ne_m)
        seen += int(da.sum())
    assert seen > 10                                     # the comparison saw detections
    assert ra.random() == rb.random()                    # the streams stayed in step


@pytest.mark.unit
def test_pose_camera_uses_the_measured_height_and_pitch():
    cfg = config_from_dict({"scenario": {"altitude_m": 500.0}})
    cam = PoseCamera(cfg)
    target = np.array([[60.0, 0.0, 0.0, 0.0]])           # 60 m ahead on the ground
    level = CameraPose(0.0, 0.0, 0.0, 150.0, 0.0, 0.0, 0.0)
    nose_up = CameraPose(0.0, 0.0, 0.0, 150.0, 0.0, math.radians(15.0), 0.0)
    nose_down = CameraPose(0.0, 0.0, 0.0, 150.0, 0.0, math.radians(-15.0), 0.0)
    # at 150 m the along-track half-footprint is 150 tan(15.8 deg) = 42 m: out of view level;
    # with the nose 15 deg up the belly camera looks ahead (in view), nose down behind; at the
    # configured 500 m it would be in view level: the configuration's altitude is not used
    assert not cam.visible(level, target)[0]
    assert cam.visible(nose_up, target)[0] and not cam.visible(nose_down, target)[0]
    assert points_in_quad(target[:, :2], cam.footprint(nose_up))[0]
    assert not points_in_quad(target[:, :2], cam.footprint(nose_down))[0]


# ---- pose samples -------------------------------------------------------------------------
@pytest.mark.unit
def test_sample_buffer_interpolates_and_refuses_gaps():
    b = SampleBuffer(angle_index=(1,))
    b.add(1.0, (10.0, math.radians(170)))
    b.add(1.1, (12.0, math.radians(-170)))               # yaw crosses +-180 deg
    b.add(1.6, (20.0, 0.0))
    v = b.at(1.025, 0.2)
    assert v[0] == pytest.approx(10.5)
    assert math.degrees(v[1]) == pytest.approx(175.0)    # the short way round, not through 0
    v = b.at(1.075, 0.2)
    assert math.degrees(v[1]) == pytest.approx(-175.0)
    assert b.at(1.1, 0.2) == (12.0, math.radians(-170))  # a sample at the instant: itself
    assert b.at(1.3, 0.2) is None                        # 0.2 s / 0.3 s from its samples
    assert b.at(0.9, 0.2) is None and b.at(1.7, 0.2) is None   # not bracketed
    b.add(1.05, (11.0, math.radians(180)))               # late sample: kept in order
    assert b.at(1.05, 0.2)[0] == 11.0


def _traj(t):
    """A closed-form pose: linear position, height and attitude (rad), wrapping yaw."""
    return dict(n=5.0 + 20.0 * t, e=-3.0 + 4.0 * t, h=180.0 + 0.5 * t, roll=0.2 - 0.01 * t,
                pitch=0.05 + 0.002 * t, yaw=math.remainder(3.0 + 0.05 * t, 2 * math.pi),
                vn=20.0, ve=4.0)


def _feed(core, t0, t1, traj=_traj, att_phase=0.0, pos_phase=0.0, gap=None, lpn=True):
    """Feed ATTITUDE at 20 Hz and LOCAL_POSITION_NED at 10 Hz (stamps in whole ms, in time
    order) from t0 to t1; poll after each; the frames decided."""
    msgs = []
    for k in range(int((t1 - t0) * 20) + 1):
        msgs.append((round(t0 + att_phase + k * 0.05, 3), "att"))
    if lpn:
        for k in range(int((t1 - t0) * 10) + 1):
            msgs.append((round(t0 + pos_phase + k * 0.1, 3), "pos"))
    out = []
    for t, kind in sorted(msgs):
        if gap is not None and gap[0] < t < gap[1]:
            continue
        x = traj(t)
        if kind == "att":
            core.feed(codec.Attitude(t, x["roll"], x["pitch"], x["yaw"], 0.0, 0.0, 0.0))
        else:
            core.feed(codec.LocalPosition(t, x["n"], x["e"], -x["h"], x["vn"], x["ve"], 0.0))
        out += core.poll()
    return out


@pytest.mark.unit
def test_pose_at_an_instant_is_the_interpolated_trajectory():
    core = CameraCore(config_from_dict({}), 1)
    _feed(core, 0.0, 3.0, att_phase=0.013, pos_phase=0.071)
    for t in (1.0, 1.234, 2.5):
        p, x = core.pose_at(t), _traj(t)
        for got, want in ((p.north_m, x["n"]), (p.east_m, x["e"]), (p.height_m, x["h"]),
                          (p.roll_rad, x["roll"]), (p.pitch_rad, x["pitch"]),
                          (p.yaw_rad, x["yaw"])):
            assert got == pytest.approx(want, abs=1e-9)
        assert p.speed_m_s == pytest.approx(math.hypot(20.0, 4.0))


# ---- the core: placement, grid, staleness -------------------------------------------------
@pytest.mark.unit
def test_targets_and_cue_translated_by_the_start_pose():
    cfg = config_from_dict({"scenario": {"n_targets": 2}})
    core = CameraCore(cfg, 42)
    core.feed(codec.LocalPosition(7.3, 812.0, -455.0, -300.0, 0.0, 0.0, 0.0))
    ref = make_scenario(cfg, np.random.default_rng(42))  # the generator, UAV at the origin
    shift = np.array([812.0, -455.0, 0.0, 0.0])
    np.testing.assert_allclose(core.targets, ref.targets + shift, rtol=0, atol=1e-12)
    prior = core.prior()
    assert prior.t_s == 7.3
    np.testing.assert_allclose(prior.means, ref.track_means + shift, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(prior.covs, ref.track_covs)
    assert core.next_frame_s == 8.0                      # the boot-aligned grid after 7.3 s


@pytest.mark.unit
def test_frames_on_the_grid_of_vehicle_time():
    core = CameraCore(config_from_dict({}), 3)
    frames = _feed(core, 3.37, 15.2, att_phase=0.004, pos_phase=0.031)
    assert [f.frame.t_s for f in frames] == [4.0, 6.0, 8.0, 10.0, 12.0, 14.0]
    assert [f.frame_seq for f in frames] == list(range(6))
    assert [s["t_s"] for s in core.record["steps"]] == [4.0, 6.0, 8.0, 10.0, 12.0, 14.0]
    for f in frames:                                      # taken with the pose at the instant
        x = _traj(f.frame.t_s)
        assert f.pose.north_m == pytest.approx(x["n"]) and f.pose.pitch_rad == pytest.approx(
            x["pitch"])
        np.testing.assert_allclose(f.frame.footprint_ne_m, footprint_corners_rpy(
            x["n"], x["e"], x["h"], x["roll"], x["pitch"], x["yaw"], TAN_W, TAN_H), atol=1e-6)
        msg = detections.encode_frame(f.frame, f.frame_seq, 0, 0, 100, 0, 0, 0)[0]
        assert msg.time_usec == round(f.frame.t_s) * 1_000_000   # stamped on vehicle time


@pytest.mark.unit
def test_stale_pose_gives_no_frame():
    core = CameraCore(config_from_dict({}), 3)
    frames = _feed(core, 0.0, 12.5, gap=(5.0, 8.5))      # telemetry lost for 3.5 s
    assert [f.frame.t_s for f in frames] == [0.0, 2.0, 4.0, 10.0, 12.0]
    assert core.counters.skipped_stale == 2
    # 0.2 s rule: samples 0.15 s either side are enough, 0.25 s after is not
    for after, ok in ((0.15, True), (0.25, False)):
        c = CameraCore(config_from_dict({}), 3)
        for t in (1.0, 1.5, 1.85, 2.0 + after, 2.5, 3.0):
            x = _traj(t)
            c.feed(codec.Attitude(t, x["roll"], x["pitch"], x["yaw"], 0.0, 0.0, 0.0))
            c.feed(codec.LocalPosition(t, x["n"], x["e"], -x["h"], 0.0, 0.0, 0.0))
            c.poll()
        assert (c.counters.frames, c.counters.skipped_stale) == ((1, 0) if ok else (0, 1))
    # attitude alone is not a pose (no LOCAL_POSITION_NED: no targets, no frames)
    c = CameraCore(config_from_dict({}), 3)
    assert _feed(c, 0.0, 5.0, lpn=False) == [] and c.prior() is None


@pytest.mark.unit
def test_low_height_and_duration():
    low = CameraCore(config_from_dict({}), 3)
    _feed(low, 0.0, 5.0, traj=lambda t: {**_traj(t), "h": 2.0})     # on the runway
    assert low.counters.frames == 0 and low.counters.skipped_low == 3
    core = CameraCore(config_from_dict({}), 3, duration_s=6.0)
    frames = _feed(core, 1.0, 20.0)
    assert [f.frame.t_s for f in frames] == [2.0, 4.0, 6.0] and core.done


@pytest.mark.unit
def test_record_feeds_sitl_summarise():
    from guidance.sitl import summarise

    core = CameraCore(config_from_dict({"scenario": {"n_targets": 2}}), 9)
    _feed(core, 0.0, 12.1)
    rec = {"summary": core.summary(), **core.record}
    samples = [{"t_s": s["t_s"], "boot_s": s["t_s"],
                "means": (np.array(s["targets"])[:, :2] + [3.0, -4.0]).tolist()}
               for s in rec["steps"]]
    zero = dict.fromkeys(("commands_sent", "plans", "plan_ms_median", "deadline_misses",
                          "plan_ms_max", "plan_latency_s_median", "plan_latency_s_max",
                          "plan_deadline_s", "energy_reported_wh", "frames", "skipped_plans",
                          "stale_events", "tracker_restarts"), 0)
    link = dict.fromkeys(("bad_data", "truncated", "bad_signature", "unknown_id",
                          "foreign_system", "not_for_us"), 0)
    out = summarise(rec, {"summary": {**zero, "rejected_fields": {}, "link": link},
                          "samples": samples}, 1.0)
    assert out["error_samples"] == 7
    assert out["error_m_mean"] == pytest.approx(5.0)      # |(3, -4)|
    assert out["frames"] == 7
    assert out["observed_pct"] == pytest.approx(rec["summary"]["observed_pct"])


# ---- the node over loopback, in-process, against a fake vehicle -----------------------------
def _drain(link: Link, wall_s: float = 0.3) -> list:
    out, end = [], time.monotonic() + wall_s
    while (m := link.recv(end)) is not None:
        out.append(m)
    return out


def _frames(msgs) -> list:
    asm, frames = detections.FrameAssembler(max_pending=64), []
    for m in msgs:
        if m.get_type() in ("DETECTION_FRAME", "DETECTION"):
            assert (m.get_srcSystem(), m.get_srcComponent()) == (1, codec.MAV_COMP_ID_CAMERA)
            done = asm.add(codec.decode(m))
            if done is not None:
                frames.append(done)
    return frames


def _pump(node: CameraNode, deadline: float) -> None:
    """Step the node until it has read everything waiting (a few idle turns)."""
    idle = 0
    while idle < 3:
        if time.monotonic() > deadline:
            raise WaitTimeout("the node did not keep up with its telemetry within 10 s")
        before = node.pose.counters.frames
        node.step(time.monotonic() + 0.002)
        idle = idle + 1 if node.pose.counters.frames == before else 0


@pytest.mark.scenario
def test_node_over_loopback_with_faults(tmp_path):
    p_pose, p_to = free_udp_port(), free_udp_port()
    listener = Link(f"udpin:{LOCALHOST}:{p_to}", source_system=255, source_component=190)
    node = CameraNode(config_from_dict({}), 4, f"udpin:{LOCALHOST}:{p_pose}",
                      f"udpout:{LOCALHOST}:{p_to}", cue_out=str(tmp_path / "cue.yaml"))
    vehicle = Link(f"udpout:{LOCALHOST}:{p_pose}", source_system=1, source_component=1)
    other = Link(f"udpout:{LOCALHOST}:{p_pose}", source_system=1, source_component=100)
    try:
        vehicle.send(codec.encode_heartbeat(codec.MAV_TYPE_FIXED_WING,
                                            codec.MAV_AUTOPILOT_ARDUPILOTMEGA, 0, 0))
        for _ in range(5):
            node.step(time.monotonic() + 0.05)
        deadline = time.monotonic() + 10.0
        for t in np.round(np.arange(0.0, 12.51, 0.05), 3):
            if 5.0 < t < 8.5:
                continue                                  # telemetry lost
            x = _traj(t)
            vehicle.send(codec.encode_attitude(t, x["roll"], x["pitch"], x["yaw"]))
            other.send(codec.encode_attitude(t, 1.0, 1.0, 1.0))   # not the autopilot: ignored
            if round(t * 1000) % 100 == 0:
                if t == 3.0:                              # a broken field: counted, dropped
                    vehicle.send(fovtrack.MAVLink_local_position_ned_message(
                        3000, float("nan"), 0.0, -100.0, 0.0, 0.0, 0.0))
                else:
                    vehicle.send(codec.encode_local_position_ned(t, x["n"], x["e"], -x["h"],
                                                                 x["vn"], x["ve"], 0.0))
            _pump(node, deadline)
        got = _drain(listener)
        asked = _drain(vehicle)
    finally:
        for link in (vehicle, other, listener):
            link.close()
        node.close()
    frames = _frames(got)
    assert [f.header.time_boot_s for f in frames] == [0.0, 2.0, 4.0, 10.0, 12.0]
    for f in frames:
        x, h = _traj(f.header.time_boot_s), f.header
        assert h.pitch_rad == pytest.approx(x["pitch"], abs=1e-6)
        assert h.camera_height_m == pytest.approx(x["h"], abs=1e-3)
        np.testing.assert_allclose(h.footprint_ne_m, footprint_corners_rpy(
            x["n"], x["e"], x["h"], x["roll"], x["pitch"], x["yaw"], TAN_W, TAN_H), atol=0.05)
    rec = node.record()["summary"]
    assert rec["rejected_fields"] == {"LOCAL_POSITION_NED": 1}
    assert rec["skipped_stale"] == 2 and rec["foreign_component"] == other.counters.sent
    assert any(m.get_type() == "HEARTBEAT" and m.type == codec.MAV_TYPE_CAMERA for m in got)
    cmds = [codec.decode(m) for m in asked if m.get_type() == "COMMAND_LONG"]
    intervals = {int(c.params[0]): c.params[1] for c in cmds
                 if c.command == codec.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert intervals == {codec.MSG_ID["ATTITUDE"]: 50_000.0,
                         codec.MSG_ID["LOCAL_POSITION_NED"]: 100_000.0,
                         codec.MSG_ID["GLOBAL_POSITION_INT"]: 100_000.0}
    assert {int(c.params[0]) for c in cmds if c.command == codec.MAV_CMD_REQUEST_MESSAGE} \
        == {49, codec.MSG_ID["HOME_POSITION"]}
    cue = Prior.from_file(tmp_path / "cue.yaml")
    assert cue.t_s == 0.0
    np.testing.assert_allclose(cue.means[:, :2], node.core.scenario.track_means[:, :2]
                               + [_traj(0)["n"], _traj(0)["e"]])


@pytest.mark.unit
def test_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("MAVLINK20", "1")                 # main sets it; keep it to this test
    bad = tmp_path / "bad.yaml"
    bad.write_text("scenario: {altitude_m: -5}\n")
    p = free_udp_port()
    assert main(["--pose", f"udpin:{LOCALHOST}:{p}", "--to", f"udpout:{LOCALHOST}:{p + 1}",
                 "--scenario", str(bad)]) == 2
    assert "altitude_m" in capsys.readouterr().err
    assert main(["--to", "udpout:127.0.0.1:9"]) == 2
    assert main(["--pose", f"udpin:{LOCALHOST}:{p}", "--to", f"udpout:{LOCALHOST}:{p + 1}",
                 "--signing-key", str(tmp_path / "missing")]) == 2


# ---- end to end: the bundled sim-vehicle as the pose source ---------------------------------
@pytest.mark.scenario
def test_camera_node_on_the_sim_vehicle(tmp_path):
    """sim-vehicle (subprocess) -> udp -> camera node -> udp -> a listening Link.

    The sim starts its clock when it hears the camera's heartbeat, so the camera sees the
    vehicle from boot 0 at the origin: its targets are then the sim's own, and its frames
    must agree with the sim's truth record (pose, footprint, what was in view).
    """
    seed, duration = 3, 20.0
    cfg = config_from_dict({})
    p_pose, p_to = free_udp_port(), free_udp_port()
    listener = Link(f"udpin:{LOCALHOST}:{p_to}", source_system=255, source_component=190)
    node = CameraNode(cfg, seed, f"udpin:{LOCALHOST}:{p_pose}", f"udpout:{LOCALHOST}:{p_to}",
                      duration_s=duration, cue_out=str(tmp_path / "cue.yaml"))
    sim_json = tmp_path / "sim.json"
    sim = subprocess.Popen(
        [sys.executable, "-m", "sim_vehicle.cli", "--mavlink", f"udpout:{LOCALHOST}:{p_pose}",
         "--seed", str(seed), "--speedup", "20", "--duration", str(duration + 4),
         "--start", "any", "--start-timeout", "25", "--record", str(sim_json), "--quiet"],
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
        stderr=open(tmp_path / "sim.log", "wb"), env=env(), cwd=str(REPO))
    try:
        backstop = time.monotonic() + 25.0
        node.run(until=lambda: time.monotonic() > backstop or sim.poll() not in (None, 0))
        if not node.core.done:
            raise WaitTimeout(f"camera node not done (sim exit {sim.poll()}): "
                              f"{(tmp_path / 'sim.log').read_text()[-600:]}")
        got = _drain(listener)
        assert sim.wait(15.0) == 0
    finally:
        if sim.poll() is None:
            sim.kill()
            sim.wait(5.0)
        listener.close()
        node.close()
    truth = json.loads(sim_json.read_text())
    steps = {round(s["t_s"], 3): s for s in truth["steps"]}
    sim_frames = {round(f["t_s"], 3): f for f in truth["frames"]}
    frames = _frames(got)
    # every 2 s of vehicle time from the first frame, duration 20 s: 0, 2, ..., 18
    assert [f.header.time_boot_s for f in frames] == [2.0 * k for k in range(10)]
    assert [f.header.frame_seq for f in frames] == list(range(10))
    rec = node.record()
    n_det = 0
    for f, fr in zip(frames, rec["frames"], strict=True):
        t = f.header.time_boot_s
        n, e, _, heading, bank = steps[t]["uav"]             # the sim's truth at the instant
        h = f.header
        assert (h.camera_north_m, h.camera_east_m) == pytest.approx((n, e), abs=1e-3)
        assert (h.camera_height_m, h.pitch_rad) == pytest.approx((cfg.scenario.altitude_m, 0))
        assert (h.roll_rad, h.yaw_rad) == pytest.approx((bank, heading), abs=1e-5)
        np.testing.assert_allclose(h.footprint_ne_m, footprint_corners_ned_m(
            n, e, cfg.scenario.altitude_m, bank, heading, TAN_W, TAN_H), atol=1e-2)
        np.testing.assert_allclose(h.footprint_ne_m, sim_frames[t]["footprint_ne_m"], atol=1e-2)
        # what was in view: the sim's own camera with the same seed saw the same targets
        assert fr["detected"] == sim_frames[t]["detected"]
        targets = np.array(steps[t]["targets"])
        for d in f.detections:                               # near the truth, in its sigma
            r = measurement_cov(d.north_m - n, d.east_m - e, cfg.camera.range_sigma_frac,
                                cfg.camera.angle_sigma_rad, cfg.camera.r_eff_b_m)
            cov = np.array([[r[0], r[1]], [r[1], r[2]]])
            m2 = [float((d.pos_ne_m - x) @ np.linalg.solve(cov, d.pos_ne_m - x))
                  for x in targets[:, :2]]
            assert min(m2) < 25.0                             # within 5 sigma of a target
            n_det += 1
    assert n_det >= 1 and n_det == sum(map(sum, (fr["detected"] for fr in rec["frames"])))
    cue = Prior.from_file(tmp_path / "cue.yaml")             # the sim's own prior: the
    ref = make_scenario(cfg, np.random.default_rng(seed))    # generator's, UAV at the origin
    assert cue.t_s == 0.0
    np.testing.assert_allclose(cue.means, ref.track_means, atol=1e-9)
    assert truth["summary"]["commands"].get(str(codec.MAV_CMD_SET_MESSAGE_INTERVAL)) == 3
    assert rec["summary"]["skipped_stale"] == 0 and rec["summary"]["rejected_fields"] == {}
