"""bridge.codec: round trips through the float32 wire, wire units, rejection of bad fields."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge import codec, detections, fields, profiles
from bridge.dialect import fovtrack
from bridge.fields import FieldError, GeoOrigin
from guidance.models.camera import footprint_corners_ned_m, in_fov, points_in_quad
from guidance.models.frame import Frame, frame_problem

pytestmark = pytest.mark.unit

NAN = float("nan")


def f32(x: float) -> float:
    """What a float field becomes on the wire."""
    return float(np.float32(x))


def wire(msg):
    """Pack with one MAVLink object, parse with another: the bytes a peer would see."""
    tx = fovtrack.MAVLink(None, srcSystem=1, srcComponent=1)
    rx = fovtrack.MAVLink(None)
    rx.robust_parsing = True
    buf = msg.pack(tx)
    assert buf[0] == fovtrack.PROTOCOL_MARKER_V2          # MAVLink 2 on the wire
    out = rx.parse_buffer(buf)
    assert out is not None and len(out) == 1, out
    assert out[0].get_type() == msg.get_type()
    return out[0]


# ---- round trips ----------------------------------------------------------------------------
def test_attitude_round_trip():
    m = wire(codec.encode_attitude(12.345, 0.4, -0.1, -2.5, 0.01, -0.02, 0.2))
    a = codec.decode_attitude(m)
    assert a.time_boot_s == pytest.approx(12.345, abs=1e-9)
    assert (a.roll_rad, a.pitch_rad, a.yaw_rad) == (f32(0.4), f32(-0.1), f32(-2.5))
    assert (a.rollspeed_rad_s, a.pitchspeed_rad_s, a.yawspeed_rad_s) == (f32(0.01), f32(-0.02),
                                                                        f32(0.2))


def test_global_position_degE7_mm_cm_s_cdeg():
    m = wire(codec.encode_global_position_int(3.2, 39.0012345, -84.0054321, 799.9876, 499.9876,
                                              12.34, -5.67, 0.89, 271.25))
    # the wire holds integers in degE7, mm, cm/s and cdeg
    assert (m.lat, m.lon, m.alt, m.relative_alt) == (390012345, -840054321, 799988, 499988)
    assert (m.vx, m.vy, m.vz, m.hdg) == (1234, -567, 89, 27125)
    g = codec.decode_global_position_int(m)
    assert g.lat_deg == pytest.approx(39.0012345, abs=0.5e-7)
    assert g.lon_deg == pytest.approx(-84.0054321, abs=0.5e-7)
    assert g.alt_amsl_m == pytest.approx(799.9876, abs=0.5e-3)
    assert g.relative_alt_m == pytest.approx(499.9876, abs=0.5e-3)
    assert (g.vn_m_s, g.ve_m_s, g.vd_m_s) == pytest.approx((12.34, -5.67, 0.89), abs=0.5e-2)
    assert g.heading_deg == pytest.approx(271.25)
    unknown = wire(codec.encode_global_position_int(0, 0, 0, 0, 0, 0, 0, 0, None))
    assert unknown.hdg == fields.UINT16_MAX and codec.decode(unknown).heading_deg is None


def test_local_position_round_trip_is_float32_exact():
    vals = (1234.5678, -987.654321, -500.25, 19.87, -3.21, 0.05)
    p = codec.decode_local_position_ned(wire(codec.encode_local_position_ned(7.5, *vals)))
    assert (p.north_m, p.east_m, p.down_m, p.vn_m_s, p.ve_m_s, p.vd_m_s) == tuple(map(f32, vals))
    assert p.time_boot_s == 7.5


def test_battery_hJ_cA_mAh_mV():
    m = wire(codec.encode_battery_status(energy_consumed_wh=10.56, current_a=24.58,
                                         consumed_mah=713.4, voltage_v=14.8, remaining_pct=61))
    # 10.56 Wh = 380.16 hJ -> 380 hJ; 24.58 A = 2458 cA; 14.8 V = 14800 mV in cell 0
    assert (m.energy_consumed, m.current_battery, m.current_consumed) == (380, 2458, 713)
    assert m.voltages[0] == 14800 and set(m.voltages[1:]) == {fields.UINT16_MAX}
    b = codec.decode_battery_status(m)
    assert b.energy_consumed_wh == pytest.approx(380 / 36)
    assert b.current_a == pytest.approx(24.58) and b.consumed_mah == 713.0
    assert b.voltage_v == pytest.approx(14.8) and b.remaining_pct == 61.0


def test_battery_wire_oracles_and_unknowns():
    raw = fovtrack.MAVLink_battery_status_message(0, 0, 0, 0, [3700, 3800, 3900] + [65535] * 7,
                                                  -1, -1, 36, -1, voltages_ext=[4000, 0, 0, 0])
    b = codec.decode_battery_status(wire(raw))
    assert b.energy_consumed_wh == pytest.approx(1.0)        # 36 hJ = 1 Wh
    assert b.voltage_v == pytest.approx(15.4)                # cells summed, ext cells too
    assert b.current_a is None and b.consumed_mah is None and b.remaining_pct is None
    none = codec.decode_battery_status(wire(codec.encode_battery_status(None, None, None, None)))
    assert none == codec.Battery(None, None, None, None, None)


def test_sys_status_vfr_hud_system_time_home():
    s = codec.decode(wire(codec.encode_sys_status(14.8, 6.15, 80)))
    assert s == codec.SysStatus(pytest.approx(14.8), pytest.approx(6.15), 80.0)
    h = codec.decode(wire(codec.encode_vfr_hud(21.5, 20.25, 359.6, 0.55, 800.5, -0.25)))
    assert h.throttle_norm == 0.55 and h.heading_deg == 0.0     # 359.6 deg rounds to 0
    assert (h.airspeed_m_s, h.alt_amsl_m, h.climb_m_s) == (21.5, 800.5, -0.25)
    t = codec.decode(wire(codec.encode_system_time(1.7e9 + 0.25, 42.0)))
    assert t.time_unix_s == pytest.approx(1.7e9 + 0.25) and t.time_boot_s == 42.0
    assert codec.decode(wire(codec.encode_system_time(None, 1.0))).time_unix_s is None
    home = codec.decode(wire(codec.encode_home_position(39.0, -84.0, 300.0, time_boot_s=2.0)))
    assert (home.lat_deg, home.lon_deg, home.alt_amsl_m) == pytest.approx((39.0, -84.0, 300.0))


def test_heartbeat_vehicle_rule():
    hb = codec.decode(wire(codec.encode_heartbeat(
        codec.MAV_TYPE_FIXED_WING, codec.MAV_AUTOPILOT_ARDUPILOTMEGA,
        codec.MAV_MODE_FLAG_SAFETY_ARMED | codec.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        codec.ARDUPLANE_MODE_GUIDED)))
    assert hb.armed and hb.is_vehicle and profiles.ARDUPILOT.in_control_mode(hb)
    assert not profiles.PX4.in_control_mode(hb)
    gcs = codec.decode(wire(codec.encode_heartbeat(codec.MAV_TYPE_ONBOARD_CONTROLLER,
                                                   codec.MAV_AUTOPILOT_INVALID, 0, 0)))
    assert not gcs.is_vehicle and not gcs.armed


# ---- the command stream ---------------------------------------------------------------------
@pytest.mark.parametrize("bank", [0.0, 0.3, -0.52, 0.5236])
def test_attitude_target_quaternion_from_bank_only(bank):
    m = wire(codec.encode_attitude_target(5.0, bank, 0.62, target_system=1, target_component=1,
                                          type_mask=codec.TYPE_MASK_ARDUPLANE))
    assert m.q == [f32(math.cos(bank / 2)), f32(math.sin(bank / 2)), 0.0, 0.0]
    assert (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate) == (0.0, 0.0, 0.0)
    t = codec.decode_set_attitude_target(m)
    assert t.roll_rad == pytest.approx(bank, abs=1e-6)
    assert t.pitch_rad == 0.0 and t.yaw_rad == 0.0
    assert t.thrust_norm == f32(0.62) and t.type_mask == 198 and t.time_boot_s == 5.0


def test_attitude_target_with_pitch_for_px4():
    """q = (roll, pitch, yaw 0) in the aerospace z-y-x order: decoding gives both back."""
    m = wire(codec.encode_attitude_target(5.0, 0.4, 0.55, target_system=1, target_component=1,
                                          type_mask=codec.TYPE_MASK_PX4, pitch_rad=0.1))
    t = codec.decode_set_attitude_target(m)
    assert (t.roll_rad, t.pitch_rad, t.yaw_rad) == (pytest.approx(0.4, abs=1e-6),
                                                    pytest.approx(0.1, abs=1e-6),
                                                    pytest.approx(0.0, abs=1e-6))
    with pytest.raises(fields.FieldError, match="pitch_rad"):
        codec.encode_attitude_target(5.0, 0.0, 0.5, target_system=1, target_component=1,
                                     type_mask=7, pitch_rad=float("nan"))


def test_change_altitude_is_a_command_int_above_home():
    m = wire(codec.encode_change_altitude(1, 1, 500.0))
    assert m.get_type() == "COMMAND_INT" and m.command == 43001 and m.frame == 3
    c = codec.decode_command_int(m)
    assert c.z == 500.0 and c.params[2] == 0.0 and (c.x, c.y) == (0, 0)
    with pytest.raises(fields.FieldError):
        codec.encode_change_altitude(1, 1, 0.0)           # ArduPlane refuses 0 and -1 too


def test_type_masks_as_each_autopilot_reads_them():
    A = profiles.AxesUsed
    # ArduPlane: 198 roll only (pitch and throttle to TECS, yaw off); 134 roll + throttle;
    # 132 roll + pitch + throttle
    assert profiles.arduplane_axes(codec.TYPE_MASK_ARDUPLANE) == A(True, False, False, False)
    assert profiles.arduplane_axes(134) == A(True, False, False, True)
    assert profiles.arduplane_axes(132) == A(True, True, False, True)
    assert profiles.arduplane_axes(0) == A(True, True, True, True)     # yaw would hit the rudder
    # PX4: 7 = body rates ignored, quaternion and thrust taken; 134 would drop the attitude
    assert profiles.px4_axes(codec.TYPE_MASK_PX4) == A(True, True, True, True)
    assert profiles.px4_axes(134) == A(False, False, False, True)


def test_profiles_mode_and_speed_commands():
    m = codec.decode(wire(profiles.ARDUPILOT.set_mode(1, 1)))
    assert m.command == codec.MAV_CMD_DO_SET_MODE and m.params[:2] == (1.0, 15.0)
    m = codec.decode(wire(profiles.PX4.set_mode(1, 1)))
    assert m.params[:3] == (1.0, 6.0, 0.0) and profiles.PX4.heartbeat_mode == 6 << 16
    s = codec.decode(wire(profiles.ARDUPILOT.change_speed(1, 1, 18.0, 2.0)))
    assert (s.command, s.params[:3]) == (43000, (0.0, 18.0, 2.0))
    i = codec.decode(wire(codec.encode_set_message_interval(1, 1, 30, 20.0)))
    assert (i.command, i.params[:2]) == (511, (30.0, 50000.0))   # 20 Hz = 50000 us
    off = codec.decode(wire(codec.encode_set_message_interval(1, 1, 30, None)))
    assert off.params[1] == -1.0
    ack = codec.decode(wire(codec.encode_command_ack(511, codec.MAV_RESULT_ACCEPTED,
                                                     target_system=255, target_component=0)))
    assert (ack.command, ack.result, ack.target_system) == (511, 0, 255)


# ---- detections -----------------------------------------------------------------------------
POSE = dict(camera_north_m=120.0, camera_east_m=-40.0, camera_height_m=500.0, roll_rad=0.3,
            pitch_rad=0.0, yaw_rad=1.1)


def make_frame(geo, n: int, t_s: float = 10.5) -> Frame:
    fp = footprint_corners_ned_m(120.0, -40.0, 500.0, 0.3, 1.1, geo.tan_half_w, geo.tan_half_h)
    rng = np.random.default_rng(3)
    pos = fp.mean(axis=0) + rng.normal(0, 30, (n, 2))
    covs = np.array([[[25.0 + i, 3.0], [3.0, 16.0]] for i in range(n)]).reshape(n, 2, 2)
    return Frame(t_s=t_s, positions_ne_m=pos.reshape(n, 2), covs_ne_m2=covs, footprint_ne_m=fp)


def assemble(msgs) -> detections.AssembledFrame:
    asm = detections.FrameAssembler()
    done = [asm.add(codec.decode(wire(m))) for m in msgs]
    assert all(d is None for d in done[:-1]) and done[-1] is not None
    return done[-1]


@pytest.mark.parametrize("n", [0, 1, 3])
def test_frame_round_trip_to_tracker_frame(geo, n):
    frame = make_frame(geo, n)
    msgs = detections.encode_frame(frame, 77, **POSE)
    assert len(msgs) == n + 1 and msgs[0].det_count == n
    got = assemble(msgs).to_tracker_frame()
    assert frame_problem(got) is None
    assert got.t_s == pytest.approx(10.5, abs=1e-6)
    assert got.positions_ne_m.shape == (n, 2) and got.covs_ne_m2.shape == (n, 2, 2)
    np.testing.assert_array_equal(got.positions_ne_m, frame.positions_ne_m.astype(np.float32))
    np.testing.assert_array_equal(got.covs_ne_m2, frame.covs_ne_m2.astype(np.float32))
    np.testing.assert_array_equal(got.footprint_ne_m, frame.footprint_ne_m.astype(np.float32))


def test_frame_pose_reproduces_the_footprint_test(geo):
    """The pose sent beside the corners gives the same in-view answer as the corners."""
    h = codec.decode(wire(detections.encode_frame(make_frame(geo, 0), 1, **POSE)[0]))
    pts = h.footprint_ne_m.mean(axis=0) + np.random.default_rng(5).uniform(-400, 400, (400, 2))
    quad = points_in_quad(pts, np.array(h.footprint_ne_m))
    proj = np.array([in_fov(p[0] - h.camera_north_m, p[1] - h.camera_east_m, h.camera_height_m,
                            h.roll_rad, h.pitch_rad, h.yaw_rad, geo.tan_half_w, geo.tan_half_h)
                     for p in pts])
    assert 40 < quad.sum() < 360                 # the sample straddles the edges
    assert (quad != proj).sum() <= 2             # float32 corners: only points on an edge differ


def test_assembler_order_duplicates_losses(geo):
    msgs = [codec.decode(wire(m)) for m in detections.encode_frame(make_frame(geo, 2), 5, **POSE)]
    header, d0, d1 = msgs
    asm = detections.FrameAssembler(max_pending=2)
    assert asm.add(d1) is None and asm.add(d0) is None       # detections before their header
    out = asm.add(header)
    assert [d.index for d in out.detections] == [0, 1]
    assert asm.add(header) is None and asm.add(d0) is None   # late duplicates
    assert asm.duplicates == 2
    # a frame whose detection was lost is dropped once newer frames push it out, never
    # delivered as "saw nothing"
    lost = codec.decode(wire(detections.encode_frame(make_frame(geo, 1), 6, **POSE)[0]))
    assert asm.add(lost) is None
    for seq in (7, 8):
        header = detections.encode_frame(make_frame(geo, 0), seq, **POSE)[0]
        assert asm.add(codec.decode(wire(header)))
    assert asm.dropped_incomplete == 0
    asm.add(codec.decode(wire(detections.encode_frame(make_frame(geo, 1), 9, **POSE)[0])))
    asm.add(codec.decode(wire(detections.encode_frame(make_frame(geo, 1), 10, **POSE)[0])))
    assert asm.dropped_incomplete == 1 and asm.completed == 3


# ---- rejection ------------------------------------------------------------------------------
def _att(**kw):
    f = dict(time_boot_ms=1000, roll=0.1, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=0.0,
             yawspeed=0.0) | kw
    return fovtrack.MAVLink_attitude_message(**f)


def _det(**kw):
    f = dict(time_usec=1_000_000, frame_seq=1, index=0, x=1.0, y=2.0, cov_nn=4.0, cov_ne=0.0,
             cov_ee=4.0, score=0.9) | kw
    return fovtrack.MAVLink_detection_message(**f)


def _frame(**kw):
    f = dict(time_usec=1_000_000, frame_seq=1, det_count=0, fp_north=[10, 10, -10, -10],
             fp_east=[5, -5, -5, 5], cam_north=0, cam_east=0, cam_height=200, roll=0, pitch=0,
             yaw=0) | kw
    return fovtrack.MAVLink_detection_frame_message(**f)


def _target(**kw):
    f = dict(time_boot_ms=1, target_system=1, target_component=1, type_mask=134,
             q=[1, 0, 0, 0], body_roll_rate=0, body_pitch_rate=0, body_yaw_rate=0,
             thrust=0.5) | kw
    return fovtrack.MAVLink_set_attitude_target_message(**f)


def _gpi(**kw):
    f = dict(time_boot_ms=1, lat=390000000, lon=-840000000, alt=300000, relative_alt=0, vx=0,
             vy=0, vz=0, hdg=0) | kw
    return fovtrack.MAVLink_global_position_int_message(**f)


def _bat(**kw):
    f = dict(id=0, battery_function=0, type=0, temperature=0, voltages=[14800] + [65535] * 9,
             current_battery=100, current_consumed=10, energy_consumed=36,
             battery_remaining=50) | kw
    return fovtrack.MAVLink_battery_status_message(**f)


BAD = [
    (_att(roll=NAN), "roll"), (_att(yaw=float("inf")), "yaw"), (_att(pitch=2.0), "pitch"),
    (_att(rollspeed=1e6), "rollspeed"),
    (_gpi(lat=950000000), "lat"), (_gpi(hdg=36000), "hdg"), (_gpi(alt=-5_000_000), "alt"),
    (fovtrack.MAVLink_local_position_ned_message(1, NAN, 0, 0, 0, 0, 0), "x"),
    (fovtrack.MAVLink_local_position_ned_message(1, 0, 0, 0, 0, 1e4, 0), "vy"),
    (_bat(energy_consumed=-5), "energy_consumed"), (_bat(battery_remaining=120),
                                                   "battery_remaining"),
    (_det(x=NAN), "x"), (_det(cov_nn=-1.0), "cov_nn"), (_det(cov_ne=5.0), "cov"),
    (_det(score=1.5), "score"), (_det(time_usec=1_700_000_000_000_000), "time_usec"),
    (_frame(fp_east=[5, -5, 5, -5]), "fp_north/fp_east"),        # self-crossing
    (_frame(fp_north=[10, 10, -10, NAN]), "fp_north[3]"), (_frame(cam_height=-1), "cam_height"),
    (_target(q=[0.5, 0, 0, 0]), "q"), (_target(thrust=1.5), "thrust"),
    (_target(q=[NAN, 0, 0, 0]), "q[0]"),
]


@pytest.mark.parametrize("msg,field", BAD, ids=[f"{m.get_type()}.{f}" for m, f in BAD])
def test_bad_fields_raise_field_error(msg, field):
    with pytest.raises(FieldError) as e:
        codec.decode(wire(msg))
    assert e.value.field == field and e.value.msg_type == msg.get_type()
    assert isinstance(e.value, ValueError)


def test_encoders_refuse_what_the_wire_cannot_say():
    with pytest.raises(FieldError):
        codec.encode_attitude(1.0, NAN, 0, 0)
    with pytest.raises(FieldError):
        codec.encode_attitude_target(1.0, 0.2, 1.2, target_system=1, target_component=1,
                                     type_mask=134)
    with pytest.raises(FieldError):
        codec.encode_battery_status(None, 400.0, None, None)      # 40000 cA > int16
    with pytest.raises(FieldError):
        codec.encode_attitude(-1.0, 0, 0, 0)                        # before boot
    with pytest.raises(FieldError):
        detections.encode_detection(1.0, 1, 0, (0.0, float("inf")), np.eye(2))


def test_decode_of_unhandled_type_is_none():
    assert codec.decode(fovtrack.MAVLink_radio_status_message(1, 2, 3, 4, 5, 6, 7)) is None


# ---- geodetic <-> local ---------------------------------------------------------------------
def test_geodetic_local_round_trip_and_scale():
    o = GeoOrigin()
    lat, lon, alt = o.to_geodetic(1000.0, -2500.0, -200.0)
    assert o.to_ned(lat, lon, alt) == pytest.approx((1000.0, -2500.0, -200.0), abs=1e-6)
    assert alt == 500.0
    assert o.to_geodetic(fields.M_PER_DEG_LAT, 0, 0)[0] == pytest.approx(40.0)
    with pytest.raises(FieldError):
        GeoOrigin(lat_deg=91.0)


@pytest.mark.parametrize("dist_m,tol_m", [(1000.0, 0.05), (3000.0, 0.3), (10_000.0, 3.0)])
def test_flat_earth_error_against_great_circle(dist_m, tol_m):
    o = GeoOrigin()
    r = 6378137.0
    for bearing in np.radians([0, 45, 90, 135, 200, 300]):
        lat, lon, _ = o.to_geodetic(dist_m * math.cos(bearing), dist_m * math.sin(bearing), 0)
        p1, p2 = math.radians(o.lat_deg), math.radians(lat)
        a = (math.sin((p2 - p1) / 2) ** 2
             + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon - o.lon_deg) / 2) ** 2)
        assert abs(2 * r * math.asin(math.sqrt(a)) - dist_m) < tol_m    # haversine


def test_gps_global_origin_degE7_and_mm():
    m = wire(fovtrack.MAVLink_gps_global_origin_message(-353632610, 1491652300, 584_000, 0))
    o = codec.decode(m)
    assert (o.lat_deg, o.lon_deg, o.alt_amsl_m) == (pytest.approx(-35.363261),
                                                    pytest.approx(149.16523), 584.0)
    with pytest.raises(FieldError):
        codec.decode(wire(fovtrack.MAVLink_gps_global_origin_message(900_000_001, 0, 0, 0)))
