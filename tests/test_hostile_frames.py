"""Issue 10, impossible camera frames: every frame checked against the camera's pose at its
time, an incomplete frame never holding a real one up, pending frames bounded.

The gate (``guidance.frame_intake``) against the camera model itself (frames the simulator's
camera makes pass, each way of making one impossible fails) and closed forms; the assembler
(``bridge.detections.FrameAssembler``) with false headers; then the two cases as they were
found, in process, against a clean run of the same mission: the plans may not change.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import measured_mission

from bridge import codec, detections
from bridge.dialect import fovtrack
from guidance.config import with_overrides
from guidance.flight_metrics import tracking_metrics
from guidance.frame_intake import CameraAt, FrameGate, FrameIntake, outside_m, pose_at
from guidance.vehicle_state import UavSample
from sim_vehicle.world import Camera, UavState

SPEEDUP = 20.0


def _cfg(duration_s):
    return with_overrides(measured_mission(), {"scenario.duration_s": duration_s,
                                             "scenario.n_targets": 1})


def _wire(msg, compid=100):
    """Packed and parsed back, as the daemon gets it (float32 fields and all)."""
    mav = fovtrack.MAVLink(None, srcSystem=1, srcComponent=compid)
    return fovtrack.MAVLink(None).parse_char(bytes(msg.pack(mav)))


UAV = UavState(north_m=300.0, east_m=-120.0, speed_m_s=20.0, heading_rad=0.7, bank_rad=0.3)


def _real_frame(n_targets=3, t_s=12.0, seq=7):
    """A frame of the bundled sim's camera over targets in view: header and detections."""
    cfg = _cfg(40.0)
    cam = Camera(cfg)
    fp = cam.footprint(UAV)
    targets = np.array([[*(fp.mean(axis=0) + d), 0.0, 0.0] for d in
                        ([0.0, 0.0], [40.0, 30.0], [-60.0, 10.0])[:n_targets]])
    frame, seen = cam.observe(UAV, targets, t_s, np.random.default_rng(1))
    assert seen.all() and len(frame.positions_ne_m) == n_targets
    msgs = detections.encode_frame(frame, seq, UAV.north_m, UAV.east_m, cam.altitude_m,
                                   UAV.bank_rad, 0.0, UAV.heading_rad)
    return cfg, [codec.decode(_wire(m)) for m in msgs]


AT = CameraAt(UAV.north_m, UAV.east_m, 500.0)


# ---- the gate -------------------------------------------------------------------------------
@pytest.mark.unit
def test_a_real_frame_passes_and_each_impossible_one_is_named():
    cfg, (header, *dets) = _real_frame()
    gate = FrameGate.for_camera(cfg.camera)
    intake = FrameIntake(gate)
    assert intake.add(header, 12.0, AT) is None and intake.add(dets[0]) is None
    assert intake.add(dets[1]) is None
    frame = intake.add(dets[2])
    assert frame is not None and frame.t_s == 12.0 and len(frame.positions_ne_m) == 3
    assert not intake.dropped and not intake.notes
    cam = np.array([header.camera_north_m, header.camera_east_m])
    huge = replace(header, footprint_ne_m=cam + 10.0 * (header.footprint_ne_m - cam))
    away = replace(header, camera_north_m=header.camera_north_m + 100.0)
    high = replace(header, camera_height_m=1000.0)
    assert gate.header_problem(huge, AT)[0] == "footprint"
    assert gate.header_problem(away, AT)[0] == "pose"
    assert gate.header_problem(high, AT)[0] == "pose"
    assert gate.header_problem(header, None)[0] == "no_pose"
    # a pose whose footprint has a corner ray at the horizon sees no footprint at all
    rolled = replace(header, roll_rad=math.radians(80.0))
    assert gate.header_problem(rolled, AT)[0] == "footprint"
    # the pose and footprint of another camera height, both consistent: the vehicle is lower
    assert gate.header_problem(header, CameraAt(AT.north_m, AT.east_m, 400.0))[0] == "pose"


@pytest.mark.unit
def test_a_detection_outside_its_footprint_drops_the_frame():
    cfg, (header, *dets) = _real_frame(n_targets=1)
    gate = FrameGate.for_camera(cfg.camera)
    d = dets[0]
    sd = math.sqrt(np.linalg.eigvalsh(d.cov_ne_m2_matrix).max())
    far = replace(d, north_m=float(header.footprint_ne_m[:, 0].max() + 20.0 * sd))
    intake = FrameIntake(gate)
    assert intake.add(header, 12.0, AT) is None and intake.add(far) is None
    assert intake.dropped == {"detections": 1} and len(intake.notes) == 1
    near = replace(d, north_m=float(header.footprint_ne_m[:, 0].max() + 0.5 * sd))
    ok = detections.AssembledFrame(header, (near,), 12.0)
    assert gate.detections_problem(ok) is None         # noise at the edge of the view


@pytest.mark.unit
def test_an_impossible_frame_is_said_once_and_counted():
    cfg, (header, *_) = _real_frame(n_targets=0)
    intake = FrameIntake(FrameGate.for_camera(cfg.camera))
    cam = np.array([header.camera_north_m, header.camera_east_m])
    huge = replace(header, footprint_ne_m=cam + 300.0 * (header.footprint_ne_m - cam))
    for k in range(50):
        assert intake.add(replace(huge, frame_seq=100 + k), 12.0, AT) is None
    assert intake.dropped == {"footprint": 50} and len(intake.notes) == 1
    assert intake.add(header, 12.0, AT) is not None      # a real one after them: through


@pytest.mark.unit
def test_outside_distance_and_pose_at_closed_forms():
    square = np.array([[0.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, 0.0]])
    pts = np.array([[0.5, 0.5], [2.0, 0.5], [0.5, -3.0], [1.0, 1.0]])
    for quad in (square, square[::-1]):                    # either winding
        np.testing.assert_allclose(outside_m(pts, quad), [0.0, 1.0, 3.0, 0.0], atol=1e-12)

    class Vehicle:                                         # VehicleState's two answers
        def sample_at(self, t_s):
            return UavSample(10.0, 100.0, 50.0, 20.0, math.pi / 2) if t_s >= 10.0 else None

        def height_m(self, t_s):
            return 480.0

    at = pose_at(Vehicle(), 10.4)                          # 0.4 s east at 20 m/s
    assert (at.north_m, at.east_m, at.height_m) == pytest.approx((100.0, 58.0, 480.0))
    assert pose_at(Vehicle(), 11.5) is None and pose_at(Vehicle(), 9.0) is None


# ---- the assembler --------------------------------------------------------------------------
@pytest.mark.unit
def test_a_false_header_claiming_255_detections_does_not_hold_the_real_frame():
    """Before: the real header was a "duplicate" of the false one and the frame never came."""
    _, (header, *dets) = _real_frame()
    false = replace(header, det_count=255)
    asm = detections.FrameAssembler()
    assert asm.add(false, 12.0) is None and asm.add(header, 12.0) is None
    assert asm.add(dets[0]) is None and asm.add(dets[1]) is None
    done = asm.add(dets[2])
    assert done is not None and done.header is header and len(done.detections) == 3
    print(f"issue 10 case 3: assembler, a 255-detection header then the real 3-detection frame: "
          f"real frame completed with {len(done.detections)} detections")
    # a header with the seq of the next frame and another stamp waits apart from it
    _, (nxt, *nxt_dets) = _real_frame(n_targets=1, t_s=14.0, seq=8)
    assert asm.add(replace(nxt, det_count=255, time_boot_s=13.9), 13.9) is None
    assert asm.add(nxt, 14.0) is None
    assert asm.add(nxt_dets[0]).header is nxt


@pytest.mark.unit
def test_pending_frames_are_bounded_whatever_arrives():
    """38k false headers (the case as found grew memory by 2.4 MB; the assembler of the base
    code is bounded already: this guards it, with the headers of one frame too)."""
    _, (header, *_) = _real_frame(n_targets=0)
    asm = detections.FrameAssembler()
    for k in range(38_000):
        asm.add(replace(header, frame_seq=10_000 + k, det_count=255), 12.0)
    assert len(asm._pending) <= asm.max_pending and asm.dropped_incomplete >= 38_000 - 4
    for n in range(1, 200):                                 # one frame, 199 headers
        asm.add(replace(header, frame_seq=5, det_count=n), 12.0)
    (slot,) = [v for k, v in asm._pending.items() if k[0] == 5]
    assert len(slot[0]) == asm.MAX_HEADERS
    assert len(asm._done) <= 32
    print(f"issue 10 case 3: assembler, 38,000 false headers then 199 of one frame: pending "
          f"{len(asm._pending)} (max {asm.max_pending}), dropped incomplete "
          f"{asm.dropped_incomplete}, headers kept for the one frame {len(slot[0])}")


# ---- in process ----------------------------------------------------------------------------
def _pack(msg, compid=100) -> bytes:
    return bytes(msg.pack(fovtrack.MAVLink(None, srcSystem=1, srcComponent=compid)))


@pytest.fixture(scope="module")
def clean_60s():
    with LoopbackSitl(_cfg(60.0), 0, speedup=SPEEDUP) as rig:
        rig.fly()
    return rig.daemon_record()


def _plans(rec) -> list:
    return [(p["t_s"], p["uav"], p["controls"]) for p in rec["plans"]]


@pytest.mark.scenario
def test_empty_frames_with_a_180_km_footprint_change_nothing(clean_60s):
    """Before (80 s mission, 1,201 such frames from 30 to 42 s): 5,467 km mean error."""
    st = {"next": 20.0, "seq": 10**6}
    fp = np.array([[90e3, 90e3], [90e3, -90e3], [-90e3, -90e3], [-90e3, 90e3]])

    def inject(rig):                        # 100 a second of vehicle time for 12 s
        while st["next"] <= min(rig.vehicle_t_s, 32.0 - 1e-9):
            u = rig.sim.world.uav
            m = detections.encode_detection_frame(st["next"], st["seq"], 0, fp, u.north_m,
                                                  u.east_m, 500.0, 0.0, 0.0, u.heading_rad)
            rig.daemon_link.inbox.put(_pack(m))
            st["seq"] += 1
            st["next"] += 0.01

    with LoopbackSitl(_cfg(60.0), 0, speedup=SPEEDUP) as rig:
        rig.each_wait.append(inject)
        rig.fly()
    rec = rig.daemon_record()
    d = rec["summary"]
    assert d["frames_dropped"] == {"footprint": st["seq"] - 10**6} and st["seq"] > 10**6 + 1150
    assert d["frames"] == clean_60s["summary"]["frames"] == 30
    assert _plans(rec) == _plans(clean_60s)
    assert rig.text("guidance").count("no camera could have taken") == 1
    print(f"issue 10 case 3: {st['seq'] - 10**6} empty frames, 180 km footprint, 100/s from "
          f"20 to 32 s (60 s): dropped {d['frames_dropped']}, real frames kept {d['frames']} of "
          f"{clean_60s['summary']['frames']}, mean track error "
          f"{tracking_metrics(rig.sim_record(), rec)['error_m_mean']:.1f} m, plans == clean")


@pytest.mark.scenario
def test_a_false_header_before_each_real_frame_changes_nothing(clean_60s):
    """Before (80 s): all 40 real frames incomplete and dropped, 385 m mean error."""
    sent = [0]
    with LoopbackSitl(_cfg(60.0), 0, speedup=SPEEDUP) as rig:
        rig.boot_sim(60.0)
        send = rig.sim._send_camera

        def with_false_header(msgs):
            for m in msgs:
                if m.get_type() == "DETECTION_FRAME":
                    false = fovtrack.MAVLink_detection_frame_message(
                        m.time_usec, m.frame_seq, 255, m.fp_north, m.fp_east, m.cam_north,
                        m.cam_east, m.cam_height, m.roll, m.pitch, m.yaw)
                    rig.daemon_link.inbox.put(_pack(false))
                    sent[0] += 1
            send(msgs)

        rig.sim._send_camera = with_false_header
        rig.sim.run()
    rec = rig.daemon_record()
    d = rec["summary"]
    assert sent[0] == 30 and d["frames"] == 30 and d["assembler"]["completed"] == 30
    assert _plans(rec) == _plans(clean_60s)
    print(f"issue 10 case 3: a 255-detection false header before each real frame (60 s, "
          f"{sent[0]} sent): real frames kept {d['frames']} of {sent[0]}, assembler "
          f"{d['assembler']}, mean track error "
          f"{tracking_metrics(rig.sim_record(), rec)['error_m_mean']:.1f} m, plans == clean")


@pytest.mark.scenario
def test_false_headers_leave_no_memory_behind_in_the_daemon():
    """Before: 38k false headers grew memory by 2.4 MB that never came back (about 63 B each:
    the daemon's map of header times by seq, emptied only by frames that completed). Here a
    tenth of them (the gate costs ~0.7 ms a header under tracemalloc), copies of a real header
    claiming 255 detections, through the daemon mid-mission: traced memory after them,
    collected, within 50 kB (the old map: ~240 kB), and real frames complete after them."""
    import gc
    import tracemalloc

    n, out, last = 3_800, {}, []
    with LoopbackSitl(_cfg(16.0), 0, speedup=SPEEDUP) as rig:
        rig.boot_sim(16.0)
        send, d = rig.sim._send_camera, rig.daemon

        def flood(msgs):
            if not out and last and rig.sim.world.t_s >= 8.0:
                m, parse = last[0], fovtrack.MAVLink(None).parse_char
                fakes = [parse(_pack(fovtrack.MAVLink_detection_frame_message(
                    m.time_usec, 10_000 + k, 255, m.fp_north, m.fp_east, m.cam_north, m.cam_east,
                    m.cam_height, m.roll, m.pitch, m.yaw))) for k in range(n)]
                out["frames"] = d.frames.assembler.completed
                gc.collect()
                tracemalloc.start()
                try:
                    base = tracemalloc.get_traced_memory()[0]
                    for f in fakes:
                        d._handle(f)
                    gc.collect()
                    out["grown_b"] = tracemalloc.get_traced_memory()[0] - base
                finally:
                    tracemalloc.stop()
            last[:] = [m for m in msgs if m.get_type() == "DETECTION_FRAME"] or last
            send(msgs)

        rig.sim._send_camera = flood
        rig.sim.run()
    a = rig.daemon_record()["summary"]["assembler"]
    assert out["grown_b"] < 50_000 and a["dropped_incomplete"] >= n - 4
    assert a["completed"] >= out["frames"] + 3                 # real frames go on after them
    print(f"issue 10 case 3: {n} false 255-detection headers into the daemon at 8 s (16 s): "
          f"traced memory growth {out['grown_b']} B after collection, dropped incomplete "
          f"{a['dropped_incomplete']}, real frames completed {out['frames']} before, "
          f"{a['completed']} by the end")
