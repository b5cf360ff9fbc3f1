"""For the operator (issue 13): the tracks on a ground station's map, point-to-track (ROI) and
the lost-target rule.

Oracles: the map messages are parsed by stock pymavlink's common dialect (what MAVProxy and
every pymavlink station read them with), not by our codec; the lost rule against timelines
worked by hand; in flight, the published track against the simulated truth, the ROI against
the target it was placed beside, and the lost actions against the vehicle's own mode.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as stock

from bridge import codec
from bridge.commands import CommandInt, CommandLong
from bridge.dialect import fovtrack
from bridge.fields import FieldError, GeoOrigin
from bridge.map_messages import (
    ADSB_FLAGS,
    MAV_CMD_DO_SET_ROI_LOCATION,
    MAV_CMD_DO_SET_ROI_NONE,
    TRACK_ICAO_BASE,
    TRACKING_ACTIVE,
    TRACKING_ERROR,
    TrackFix,
    decode_roi,
    encode_track_adsb,
    encode_tracking_geo_status,
)
from guidance.config import LostConfig, with_overrides
from guidance.cue import Prior
from guidance.operator import LOST, REACQUIRED, TrackWatch, roi_track
from guidance.planner.baselines import standoff_radius_m
from guidance.sitl import default_config
from tests.loopback_sitl import LoopbackSitl

pytestmark = pytest.mark.unit

FIX = TrackFix(39.0012345, -84.0054321, 300.0, 12.5, 3.0, -4.0, 1.5, 520.0, 7.2)


def _stock_parse(msg):
    """Pack with our dialect, parse with stock pymavlink's common.xml: one message back."""
    buf = bytes(msg.pack(fovtrack.MAVLink(None, srcSystem=1, srcComponent=191)))
    got = stock.MAVLink(None).parse_buffer(buf)
    assert got is not None and len(got) == 1
    return got[0]


# ---- the messages ---------------------------------------------------------------------------

def test_geo_status_as_stock_pymavlink_reads_it():
    m = _stock_parse(encode_tracking_geo_status(FIX, TRACKING_ACTIVE))
    assert m.get_type() == "CAMERA_TRACKING_GEO_STATUS" and m.tracking_status == 1
    assert (m.lat, m.lon) == (390012345, -840054321)
    assert m.alt == pytest.approx(300.0) and m.h_acc == pytest.approx(12.5)
    assert math.isnan(m.v_acc) and math.isnan(m.hdg_acc)
    assert (m.vel_n, m.vel_e, m.vel_d) == pytest.approx((3.0, -4.0, 0.0))
    assert m.vel_acc == pytest.approx(1.5) and m.dist == pytest.approx(520.0)
    assert m.hdg == pytest.approx(math.atan2(-4.0, 3.0))
    # an unbounded sigma is "unknown", never a huge number on the map
    far = TrackFix(**{**FIX.__dict__, "sigma_m": math.inf})
    assert math.isnan(_stock_parse(encode_tracking_geo_status(far, TRACKING_ERROR)).h_acc)
    with pytest.raises(FieldError):
        encode_tracking_geo_status(TrackFix(**{**FIX.__dict__, "lat_deg": 91.0}), 1)


def test_each_track_as_an_adsb_vehicle_stock_pymavlink_reads():
    m = _stock_parse(encode_track_adsb(1, FIX, lost=False))
    assert m.get_type() == "ADSB_VEHICLE" and m.ICAO_address == TRACK_ICAO_BASE + 1
    assert m.callsign == "TRK2" and m.flags == ADSB_FLAGS and m.tslc == 7
    assert (m.lat, m.lon, m.altitude) == (390012345, -840054321, 300_000)
    assert m.hor_velocity == 500                                     # 5 m/s in cm/s
    assert m.heading == round(math.degrees(math.atan2(-4.0, 3.0)) % 360 * 100)
    lost = _stock_parse(encode_track_adsb(0, TrackFix(**{**FIX.__dict__,
                                                         "since_detection_s": math.inf}), True))
    assert lost.callsign == "TRK1LOST" and lost.tslc == 255


def test_roi_commands_decode_in_both_forms_and_bad_places_are_refused():
    long_ = CommandLong(1, 191, MAV_CMD_DO_SET_ROI_LOCATION, 0,
                        (0.0, 0.0, 0.0, 0.0, 39.001, -84.002, 5.0))
    roi = decode_roi(long_)
    assert roi.location and (roi.lat_deg, roi.lon_deg, roi.alt_m) == (39.001, -84.002, 5.0)
    int_ = CommandInt(1, 191, MAV_CMD_DO_SET_ROI_LOCATION, 3, (0.0,) * 4, 390010000,
                      -840020000, 5.0)
    assert decode_roi(int_).lat_deg == pytest.approx(39.001, abs=1e-9)
    assert not decode_roi(CommandLong(1, 191, MAV_CMD_DO_SET_ROI_NONE, 0, (0.0,) * 7)).location
    assert decode_roi(CommandLong(1, 191, 176, 0, (0.0,) * 7)) is None
    for lat, lon in ((91.0, 0.0), (math.nan, 0.0), (0.0, 181.0)):
        with pytest.raises(FieldError):
            decode_roi(CommandLong(1, 191, MAV_CMD_DO_SET_ROI_LOCATION, 0,
                                   (0.0, 0.0, 0.0, 0.0, lat, lon, 0.0)))


# ---- the lost rule --------------------------------------------------------------------------

def _cov(sd):
    return np.diag([sd**2 / 2, sd**2 / 2, 1.0, 1.0])        # sqrt(trace of position) = sd


def test_a_track_is_lost_after_the_quiet_time_and_back_on_its_next_detection():
    w = TrackWatch(LostConfig(after_s=30.0, sigma_m=100.0), 2, t0_s=10.0)
    covs = np.stack([_cov(20.0), _cov(20.0)])
    w.on_counts(10.0, [0, 0])
    assert w.check(39.9, covs) == []                     # never detected: from the start
    assert w.check(40.0, covs) == [(0, LOST), (1, LOST)] and w.all_lost
    w.on_counts(42.0, [1, 0])                            # track 1 detected at 42 s
    assert w.check(42.0, covs) == [(0, REACQUIRED)] and not w.all_lost
    assert w.check(71.9, covs) == []
    assert w.check(72.0, covs) == [(0, LOST)]            # 30 s after its detection
    assert w.primary() == 0                              # the only one ever detected


def test_once_detected_a_track_is_lost_when_its_sigma_grows_past_the_bound():
    w = TrackWatch(LostConfig(after_s=300.0, sigma_m=100.0), 1, t0_s=0.0)
    w.on_counts(0.0, [0])
    assert w.check(1.0, np.stack([_cov(500.0)])) == []   # a wide prior is not lost: never seen
    w.on_counts(2.0, [1])
    assert w.check(3.0, np.stack([_cov(99.0)])) == []
    assert w.check(4.0, np.stack([_cov(101.0)])) == [(0, LOST)]
    w.restart(0, 5.0)                                    # a ROI: counted from there again
    assert w.check(5.0, np.stack([_cov(101.0)])) == [(0, REACQUIRED)]
    assert w.since_detection_s(0, 6.0) == math.inf


def test_the_primary_track_is_the_latest_detected_that_is_not_lost():
    w = TrackWatch(LostConfig(after_s=10.0, sigma_m=1e4), 3, t0_s=0.0)
    w.on_counts(0.0, [0, 0, 0])
    assert w.primary() == 0
    w.on_counts(1.0, [0, 1, 0])
    w.on_counts(5.0, [0, 1, 1])
    assert w.primary() == 2
    covs = np.stack([_cov(10.0)] * 3)
    w.check(14.0, covs)                                  # track 2 lost at 11 s, 3 not yet
    assert w.lost == [True, True, False] and w.primary() == 2
    w.check(16.0, covs)                                  # all lost: the latest detected
    assert w.all_lost and w.primary() == 2


def test_a_roi_replaces_the_track_whose_gate_holds_it_else_the_most_uncertain():
    means = np.array([[0.0, 0.0, 0, 0], [1000.0, 0.0, 0, 0], [0.0, 3000.0, 0, 0]])
    covs = np.stack([_cov(30.0), _cov(30.0), _cov(300.0)])
    gate = 9.21                                          # chi2(2) at 0.99
    assert roi_track(means, covs, 1040.0, 10.0, gate) == 1
    assert roi_track(means, covs, 20.0, -20.0, gate) == 0
    assert roi_track(means, covs, 5000.0, 5000.0, gate) == 2      # in no gate


# ---- in flight: the daemon and the bundled vehicle, in process ------------------------------

SPEEDUP = 20.0


class Station:
    """A ground station joined to the daemon's link: what it hears, at the vehicle's time."""

    def __init__(self, rig: LoopbackSitl):
        self.rig = rig
        self.link = rig.net.link(name="station", source_system=255, source_component=190,
                                 clock=rig.wall)
        rig.net.join(self.link, rig.daemon_link)
        self.heard: list[tuple[float, object]] = []
        rig.each_wait.append(lambda r: self.drain())

    def drain(self) -> None:
        while (msg := self.link.recv(self.rig.wall())) is not None or self.link.waiting:
            if msg is not None and msg.get_srcComponent() == 191:
                self.heard.append((self.rig.vehicle_t_s, msg))

    def of(self, mtype: str) -> list[tuple[float, object]]:
        return [(t, m) for t, m in self.heard if m.get_type() == mtype]

    def send_roi(self, lat_deg: float | None, lon_deg: float | None = None) -> None:
        cmd = MAV_CMD_DO_SET_ROI_NONE if lat_deg is None else MAV_CMD_DO_SET_ROI_LOCATION
        self.link.send(codec.encode_command_long(
            1, 191, cmd, (0.0, 0.0, 0.0, 0.0, lat_deg or 0.0, lon_deg or 0.0, 0.0)))

    def texts(self) -> list[tuple[float, str]]:
        return [(t, m.text) for t, m in self.of("STATUSTEXT")]


def _truth_at(sim_record: dict, t_s: float) -> np.ndarray:
    """The targets (n, 4) at ``t_s``: the last recorded step before it, moved on at its
    velocity (the targets fly straight between the record's steps)."""
    steps = [s for s in sim_record["steps"] if s["t_s"] <= t_s + 1e-9] or sim_record["steps"]
    x = np.array(steps[-1]["targets"], float)
    dt = t_s - steps[-1]["t_s"]
    return np.column_stack([x[:, :2] + x[:, 2:] * dt, x[:, 2:]])


def test_the_published_track_follows_the_target_on_the_map():
    cfg = with_overrides(default_config(), {"scenario.duration_s": 120.0})
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        gcs = Station(rig)
        rig.fly()
    sim = rig.sim_record()
    origin = GeoOrigin(cfg.origin.lat_deg, cfg.origin.lon_deg, cfg.origin.alt_amsl_m)
    geo, adsb = gcs.of("CAMERA_TRACKING_GEO_STATUS"), gcs.of("ADSB_VEHICLE")
    dist = []
    for t, m in geo:
        n, e, _ = origin.to_ned(m.lat * 1e-7, m.lon * 1e-7, m.alt)
        truth = _truth_at(sim, t)[0]
        dist.append(math.hypot(n - truth[0], e - truth[1]))
    span = geo[-1][0] - geo[0][0]
    print(f"issue 13: {len(geo)} CAMERA_TRACKING_GEO_STATUS ({(len(geo) - 1) / span:.2f} Hz), "
          f"{len(adsb)} ADSB_VEHICLE; published position against the truth: median "
          f"{np.median(dist):.1f} m, p90 {np.percentile(dist, 90):.1f} m")
    assert (len(geo) - 1) / span == pytest.approx(1.0, rel=0.05)
    assert len(adsb) == pytest.approx(len(geo), abs=2)
    assert all(m.callsign == "TRK1" for _, m in adsb)
    assert np.median(dist) < 10.0 and np.percentile(dist, 90) < 30.0
    assert sum(m.tracking_status == TRACKING_ACTIVE for _, m in geo) == len(geo)
    # the sigma it reports is the tracker's: the truth is within 3 of them most of the time
    assert np.mean([d < 3 * max(m.h_acc, 1.0) for d, (_, m) in zip(dist, geo, strict=True)]) > 0.9


def _cue_mirrored(rig: LoopbackSitl) -> None:
    """The daemon's cue puts the target where it is not (its position mirrored through the
    origin), with the scenario's confident sigma: a target the cue never named."""
    prior = rig.daemon.ctl.prior
    means = prior.means.copy()
    means[0, :2] *= -1.0
    rig.daemon.ctl.set_prior(Prior(means, prior.covs, prior.t_s))


def test_a_roi_beside_an_unnamed_target_finds_it():
    cfg = with_overrides(default_config(), {"scenario.duration_s": 180.0,
                                            "scenario.target_spawn_radius_m": 1000.0})
    origin = GeoOrigin(cfg.origin.lat_deg, cfg.origin.lon_deg, cfg.origin.alt_amsl_m)
    t_roi = 6.0
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        gcs = Station(rig)
        _cue_mirrored(rig)

        def roi(r):
            tgt = r.sim.world.targets[0]
            lat, lon, _ = origin.to_geodetic(tgt[0] + 300.0 * math.cos(1.0),
                                             tgt[1] + 300.0 * math.sin(1.0), 0.0)
            gcs.send_roi(lat, lon)
        rig.at(t_roi, roi)
        rig.fly()
    sim = rig.sim_record()
    detected = [f["t_s"] for f in sim["frames"] if any(f["detected"])]
    assert not [t for t in detected if t < t_roi]          # far from the plane, and the cue
    first = detected[0]
    acks = [m for _, m in gcs.of("COMMAND_ACK") if m.command == MAV_CMD_DO_SET_ROI_LOCATION]
    # the track's sigma from the published geo status: first time under 20 m
    under = [t for t, m in gcs.of("CAMERA_TRACKING_GEO_STATUS") if t > t_roi and m.h_acc < 20]
    print(f"issue 13: ROI 300 m from the target at t={t_roi:.0f} s: first detection "
          f"{first - t_roi:.1f} s later, track sigma under 20 m {under[0] - t_roi:.1f} s later")
    assert [a.result for a in acks] == [codec.MAV_RESULT_ACCEPTED]
    assert any(text.startswith("ROI: track 1") for _, text in gcs.texts())
    assert first - t_roi < 120.0 and under and under[0] - t_roi < 150.0
    err = [math.hypot(*(np.array(s["means"][0]) - _truth_at(sim, s["t_s"])[0][:2]))
           for s in rig.daemon.samples if s["t_s"] > first + 20.0]
    assert np.median(err) < 15.0                            # and it stays on it


def _outrun(action: str):
    """A target faster than the plane (35 m/s against 25 at most): lost for good."""
    return with_overrides(default_config(), {
        "scenario.duration_s": 60.0, "scenario.target_speed_m_s": 35.0,
        "lost.after_s": 20.0, "lost.action": action})


@pytest.mark.parametrize("action,mode", [("rtl", "RTL"), ("hand_back", "LOITER"),
                                         ("loiter", "GUIDED"), ("search", "GUIDED")])
def test_each_lost_action_on_a_target_that_outruns_the_plane(action, mode):
    with LoopbackSitl(_outrun(action), 0, speedup=SPEEDUP) as rig:
        gcs = Station(rig)
        modes = []
        rig.each_wait.append(lambda r: modes.append((r.vehicle_t_s, r.sim.autopilot.mode)))
        rig.fly()
    lost = [t for t, text in gcs.texts() if text.startswith("track 1 lost")]
    assert lost, gcs.texts()
    t_lost = lost[0]
    changed = [(t, m) for t, m in modes if m != "GUIDED"]
    plans_after = [p for p in rig.daemon.plans if p["t_s"] > t_lost + 5.0]
    kinds = {rig.daemon.ctl.plan.result.message} if rig.daemon.ctl.plan else set()
    print(f"issue 13: lost.action {action}: target lost at t={t_lost:.1f} s; vehicle mode "
          f"{changed[0][1] if changed else 'GUIDED'} from t="
          f"{changed[0][0] if changed else float('nan'):.1f} s; {len(plans_after)} plans after")
    if mode == "GUIDED":
        assert not changed and plans_after
        if action == "loiter":
            assert kinds == {"vector_field"}
            assert any("loitering" in text for _, text in gcs.texts())
            # on the orbit about the estimate it lost: the standoff radius sqrt(h V^2 / g)
            c = np.array(rig.daemon.desk.loiter_ne_m)
            r = [np.linalg.norm(np.array(x["uav"][:2]) - c)
                 for x in rig.sim_record()["steps"] if x["t_s"] > t_lost + 30.0]
            radius = standoff_radius_m(500.0, 16.0)
            print(f"issue 13: loiter: median {np.median(r):.0f} m from the estimate it lost, "
                  f"standoff radius {radius:.0f} m")
            assert r and np.median(r) == pytest.approx(radius, rel=0.25), (np.median(r), radius)
    else:
        assert changed and changed[0][1] == mode and 0.0 <= changed[0][0] - t_lost < 2.0
        assert all(m == mode for t, m in modes if t > changed[0][0])
        assert not plans_after or rig.daemon.counters.commands_sent > 0
        assert rig.daemon.handover.state == "released"
        assert sum(text.startswith("all tracks lost") for _, text in gcs.texts()) == 1
    geo = [m for t, m in gcs.of("CAMERA_TRACKING_GEO_STATUS") if t > t_lost + 1.0]
    assert geo and all(m.tracking_status == TRACKING_ERROR for m in geo)
    assert all(m.callsign == "TRK1LOST" for t, m in gcs.of("ADSB_VEHICLE") if t > t_lost + 1.0)


def test_roi_none_hands_back_and_bad_or_foreign_commands_are_answered_so():
    cfg = with_overrides(default_config(), {"scenario.duration_s": 60.0})
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        gcs = Station(rig)
        modes = []
        rig.each_wait.append(lambda r: modes.append((r.vehicle_t_s, r.sim.autopilot.mode)))
        rig.at(10.0, lambda r: gcs.send_roi(91.0, 0.0))                  # no such latitude
        rig.at(12.0, lambda r: gcs.link.send(codec.encode_command_long(1, 191, 183)))  # servo
        rig.at(14.0, lambda r: gcs.link.send(codec.encode_command_long(
            1, 1, MAV_CMD_DO_SET_ROI_NONE)))                               # the autopilot's
        rig.at(20.0, lambda r: gcs.send_roi(None))
        rig.fly()
    acks = [(m.command, m.result) for _, m in gcs.of("COMMAND_ACK")]
    assert acks == [(MAV_CMD_DO_SET_ROI_LOCATION, codec.MAV_RESULT_DENIED),
                    (183, codec.MAV_RESULT_UNSUPPORTED),
                    (MAV_CMD_DO_SET_ROI_NONE, codec.MAV_RESULT_ACCEPTED)]
    texts = [text for _, text in gcs.texts()]
    assert any(t.startswith("ROI refused: latitude") for t in texts)
    assert "ROI none: LOITER" in texts
    left = [t for t, m in modes if m != "GUIDED"]
    assert left and 20.0 <= left[0] < 21.0 and all(m == "LOITER" for t, m in modes if t > left[0])
    idle = [m.tracking_status for t, m in gcs.of("CAMERA_TRACKING_GEO_STATUS") if t > 21.0]
    assert idle and set(idle) == {0}                                       # IDLE
    assert rig.daemon.summary()["operator"]["roi_none"] == 1


# ---- watching a run -------------------------------------------------------------------------

def test_guidance_sitl_s_bar_reads_the_sim_s_progress_lines():
    import io

    from guidance.sitl import MissionProgress
    out = io.StringIO()
    bar = MissionProgress(100.0, stream=out)
    bar("sim-vehicle: heard system 1 component 191 (type 18)")
    bar("sim-vehicle: t=50 s: energy 1.57 Wh, observed 64 %, track error 3.1 m, guided")
    bar("sim-vehicle: t=100 s: energy 3.10 Wh, observed 70, 12 %, guided")
    bar.close()
    text = out.getvalue()
    assert "heard system 1 component 191" in text
    assert "50/100 vehicle seconds (50%)" in text and "observed 64 %, error 3.1 m" in text
    assert "100/100 vehicle seconds (100%)" in text and "observed 70, 12 %" in text
    assert bar.bar.done == 100


def test_the_map_marks_lost_periods_and_roi_cues(tmp_path):
    from guidance.sitl import _operator_marks
    path = np.array([[t, 10.0 * t, 0.0] for t in range(0, 101, 5)], float)   # boot time
    daemon = {"samples": [{"t_s": 1000.0, "boot_s": 0.0, "means": [[0, 0]]}],
              "events": [{"t_s": 1020.0, "event": "track 1 lost", "track": 0, "change": "lost"},
                         {"t_s": 1030.0, "event": "track 2 lost", "track": 1, "change": "lost"},
                         {"t_s": 1040.0, "event": "track 1 reacquired", "track": 0,
                          "change": "reacquired"},
                         {"t_s": 1050.0, "event": "track 2 reacquired", "track": 1,
                          "change": "reacquired"},
                         {"t_s": 1060.0, "event": "roi: track 2", "track": 1,
                          "roi_ne_m": [5.0, -7.0]},
                         {"t_s": 1090.0, "event": "track 2 lost", "track": 1, "change": "lost"}]}
    lost, rois = _operator_marks(daemon, path)
    assert [seg[:, 0].tolist() for seg in lost] == [[200.0, 250.0, 300.0, 350.0, 400.0,
                                                    450.0, 500.0], [900.0, 950.0, 1000.0]]
    assert rois == [(5.0, -7.0)]

    from guidance import mapview
    png = mapview.draw(tmp_path / "m.png", path[:, 1:], np.zeros((3, 1, 2)), [], "t",
                       None, lost, rois)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_a_second_loss_after_letting_go_asks_for_nothing_more():
    """ArduPlane SITL, lost.action rtl: reacquired in RTL and lost again, the daemon asked for
    RTL a second time. Once it has let go, a loss is said, and nothing is asked."""
    cfg = with_overrides(_outrun("rtl"), {"lost.after_s": 5.0})
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        gcs = Station(rig)
        d, modes = rig.daemon, []
        send = d._send_long
        d._send_long = lambda msg: (modes.append(msg.param2) if msg.command == 176 else None,
                                    send(msg))
        rig.at(30.0, lambda r: setattr(d.desk, "acted", False))   # as after a reacquisition
        rig.fly()
    texts = [text for _, text in gcs.texts()]
    assert texts.count("all tracks lost: RTL") == 1
    assert modes == [11.0] and rig.sim.autopilot.mode == "RTL"


def test_no_tracks_as_adsb_to_px4_unless_asked():
    from guidance.config import PublishConfig
    from guidance.operator import MapPublisher
    assert MapPublisher.from_config(PublishConfig(), "ardupilot").tracks_hz == 1.0
    assert MapPublisher.from_config(PublishConfig(), "px4").tracks_hz == 0.0
    assert MapPublisher.from_config(PublishConfig(adsb_on_px4=True), "px4").tracks_hz == 1.0
    assert MapPublisher.from_config(PublishConfig(), "px4").geo_status_hz == 1.0
    off = MapPublisher.from_config(PublishConfig(enabled=False), "ardupilot")
    assert (off.geo_status_hz, off.tracks_hz) == (0.0, 0.0)
