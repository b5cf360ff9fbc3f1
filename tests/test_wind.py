"""Wind in the world (issue 11, item 1): the UAV flies in the air mass, the sim says so.

Still air is the code before wind float for float (the literals below were recorded from it);
in wind the closed forms hold: a straight flight drifts by ``w t``, a constant-bank circle comes
back to its air heading after ``2 pi V / (g tan(phi))`` displaced by ``w T``, the ground speed
swings between ``V - w`` and ``V + w``, and the path relative to the air is the still-air path.
The sim's telemetry (VFR_HUD, WIND, the position messages) is checked against that truth, in
the pure ``streams.telemetry`` and over the loopback wire of ``tests/loopback_sitl.py``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from bridge import codec
from bridge.dialect import fovtrack
from bridge.fields import FieldError, GeoOrigin
from guidance.config import ConfigError, config_from_dict, load_config, with_overrides
from guidance.mission import run_mission
from guidance.models.kinematics import GRAVITY_M_S2
from guidance.models.wind import GUST_TAU_S, gust_step, wind_from, wind_ne_m_s
from guidance.sitl import default_config
from sim_vehicle import streams
from sim_vehicle.vehicle import SimWorld
from sim_vehicle.world import UavState
from tests.loopback_sitl import LoopbackSitl

pytestmark = pytest.mark.unit

V = 20.0                                  # airspeed of the closed forms, m/s


def _cfg(**scenario):
    return config_from_dict({"scenario": scenario})


def _world(uav: UavState, **scenario) -> SimWorld:
    """A sim world (0.02 s ticks) with the UAV put where the test wants it."""
    w = SimWorld(_cfg(**scenario), 0)
    w.uav = uav
    return w


def wire(msg):
    """Pack and parse: the message a peer decodes (float32 fields)."""
    out = fovtrack.MAVLink(None).parse_buffer(msg.pack(fovtrack.MAVLink(None, 1, 1)))
    assert out is not None and len(out) == 1
    return out[0]


# ---- still air is the code before wind, float for float ----------------------------------
# run_mission, 100 s, on the base code (before wind): energy, mean error, observed %, the
# UAV's last recorded state (north, east, speed, heading)
BEFORE = {
    ("robust", 1, 0): (3.2062931488312554, 7.675763716374374, [72.0],
                       (-1106.7179721815614, -123.66612203583969, 16.0, -2.7609504025606206)),
    ("robust", 2, 3): (3.356911366518507, 12.778891429691392, [40.0, 46.0],
                       (896.4691672762884, -145.25535768948447, 25.0, -0.3928267804846185)),
    ("paper", 1, 5): (3.324672506567719, 18.00850257024244, [48.0],
                      (431.1174804132148, -990.7073661507338, 16.0, -1.4942676237463555)),
}
STILL = ({}, {"wind_speed_m_s": 0.0, "wind_from_deg": "random", "gust_sigma_m_s": 0.0})


@pytest.mark.parametrize("still", STILL, ids=["keys absent", "keys at zero, random direction"])
@pytest.mark.parametrize("case", BEFORE, ids=[f"{m}-{n}t-seed{s}" for m, n, s in BEFORE])
def test_still_air_run_mission_is_the_base_code_s(case, still):
    mode, n_targets, seed = case
    cfg = config_from_dict({"mode": mode, "scenario": {"n_targets": n_targets,
                                                       "duration_s": 100.0, **still}})
    r = run_mission(cfg, seed, record=True)
    energy, error, observed, uav_end = BEFORE[case]
    assert (r.energy_wh, r.observed_pct) == (energy, observed)
    # the mean of the errors to its last bits: numpy's sum takes the CPU's kernels (AMD EPYC:
    # 12.778891429691397 for 12.778891429691392), as test_modes_unchanged allows
    assert r.error_m_mean == pytest.approx(error, rel=1e-12)
    assert tuple(r.history["uav"][-1]) == uav_end


def test_still_air_sim_world_at_50_hz_is_the_base_code_s():
    """The sim-vehicle's world (0.02 s ticks, clutter, two targets) stepped with varying
    controls: the base code's state, energy and last frame, float for float."""
    cfg = config_from_dict({"scenario": {"n_targets": 2}, "camera": {"clutter_per_frame": 1.0}})
    w = SimWorld(cfg, 11)
    detected = 0
    for i in range(3000):
        if w.frame_due():
            frame, seen, _ = w.observe()
            detected += int(seen.sum())
        w.advance(0.5 * math.sin(i / 300), 0.4 * math.sin(i / 170))
    u = w.uav
    assert (u.north_m, u.east_m, u.speed_m_s, u.heading_rad, w.battery.energy_j) == (
        -33.49545591110243, -1220.6804483365936, 24.51993098135658, -1.8818295552887097,
        7065.459717161681)
    assert detected == 8 and float(frame.positions_ne_m.sum()) == -848.6136515142107
    assert w.air.rng is None and w.ground_velocity_ne_m_s == (
        u.speed_m_s * math.cos(u.heading_rad), u.speed_m_s * math.sin(u.heading_rad))


# ---- the keys ------------------------------------------------------------------------------
def test_wind_keys_checked_like_the_others(tmp_path):
    sc = _cfg(wind_speed_m_s=8, wind_from_deg="random", gust_sigma_m_s=1.5).scenario
    assert (sc.wind_speed_m_s, sc.wind_from_deg, sc.gust_sigma_m_s) == (8.0, "random", 1.5)
    assert _cfg(wind_from_deg=270).scenario.wind_from_deg == 270.0       # an int is a number
    assert with_overrides(default_config(), {"scenario.wind_from_deg": "random"}) \
        .scenario.wind_from_deg == "random"
    bad = {"wind_from_deg": ("north", "scenario.wind_from_deg: must be one of random or a "
                                      "number, got 'north'"),
           "wind_speed_m_s": (-1.0, "scenario.wind_speed_m_s: must be >= 0.0"),
           "gust_sigma_m_s": ("random", "scenario.gust_sigma_m_s: must be a number")}
    for key, (value, message) in bad.items():
        with pytest.raises(ConfigError) as exc:
            _cfg(**{key: value})
        assert str(exc.value).startswith(message)
    with pytest.raises(ConfigError, match=r"^scenario\.wind_from_deg: must be <= 360"):
        _cfg(wind_from_deg=361)
    with pytest.raises(ConfigError, match=r"hurricane force"):
        _cfg(wind_speed_m_s=41)
    path = tmp_path / "w.yaml"
    path.write_text("scenario:\n  wind_speed_m_s: 8\n  wind_from_deg: random\n")
    assert load_config(path).scenario.wind_on


def test_random_direction_per_seed_from_a_stream_of_its_own():
    """The direction is drawn per seed, the same for the same seed, spread round the compass,
    and wind leaves the run's generator where still air leaves it: same targets, tracks and
    generator state (so the same measurement noise frame by frame)."""
    windy = _cfg(wind_speed_m_s=8.0, wind_from_deg="random", gust_sigma_m_s=1.0)
    still = _cfg()
    dirs = []
    for seed in range(200):
        a, b = SimWorld(windy, seed), SimWorld(still, seed)
        assert a.rng.bit_generator.state == b.rng.bit_generator.state
        assert np.array_equal(a.targets, b.targets) and a.uav == b.uav
        assert np.array_equal(a.scenario.track_means, b.scenario.track_means)
        dirs.append(a.air.from_deg)
    assert SimWorld(windy, 7).air.from_deg == dirs[7] and len(set(dirs)) == 200
    resultant = abs(np.mean(np.exp(1j * np.radians(dirs))))
    assert resultant < 0.2 and 0.0 <= min(dirs) and max(dirs) < 360.0    # uniform-ish


def test_from_direction_and_vector_agree():
    """A westerly (from 270) blows towards the east; the conversion goes both ways."""
    assert wind_ne_m_s(8.0, math.radians(270.0)) == pytest.approx([0.0, 8.0], abs=1e-12)
    assert wind_ne_m_s(5.0, 0.0) == pytest.approx([-5.0, 0.0])       # from the north: south
    for from_deg in (0.0, 45.0, 135.0, 222.0, 359.0):
        speed, back = wind_from(wind_ne_m_s(6.0, math.radians(from_deg)))
        assert speed == pytest.approx(6.0) and math.degrees(back) == pytest.approx(from_deg)


# ---- the closed forms ----------------------------------------------------------------------
def test_straight_flight_drifts_by_wind_times_t():
    w = _world(UavState(0.0, 0.0, V, 0.3), wind_speed_m_s=8.0, wind_from_deg=200.0)
    wind = wind_ne_m_s(8.0, math.radians(200.0))
    n = 5000                                                           # 100 s at 0.02 s
    for _ in range(n):
        w.advance(0.0, 0.0)
    t = n * w.dt_s
    expect = t * (V * np.array([math.cos(0.3), math.sin(0.3)]) + wind)
    got = np.array([w.uav.north_m, w.uav.east_m])
    assert np.abs(got - expect).max() < 1e-9 * t * V
    assert (w.uav.speed_m_s, w.uav.heading_rad) == (V, 0.3)           # air heading kept


def test_constant_bank_circle_in_wind_drifts_by_wind_times_period():
    """Bank phi with tan(phi) = 2 pi V / (g T), T = 40 s = 2000 ticks: after T the air heading
    is back, the UAV is ``w T`` downwind of its start, and the ground speed went through
    V + w and V - w."""
    period_s, n = 40.0, 2000
    bank = math.atan(2 * math.pi * V / (GRAVITY_M_S2 * period_s))     # T = 2 pi V / (g tan)
    wind = wind_ne_m_s(8.0, math.radians(30.0))
    h0 = -1.1
    w = _world(UavState(100.0, -50.0, V, h0), wind_speed_m_s=8.0, wind_from_deg=30.0)
    speeds = []
    for _ in range(n):
        speeds.append(math.hypot(*w.ground_velocity_ne_m_s))
        w.advance(0.0, bank)
    assert w.t_s == pytest.approx(period_s)
    assert abs(math.remainder(w.uav.heading_rad - h0, 2 * math.pi)) < 1e-9
    drift = np.array([w.uav.north_m - 100.0, w.uav.east_m + 50.0])
    assert np.abs(drift - wind * period_s).max() < 1e-6                # w T = 320 m
    assert max(speeds) == pytest.approx(V + 8.0, abs=1e-3)
    assert min(speeds) == pytest.approx(V - 8.0, abs=1e-3)


def test_path_through_the_air_is_the_still_air_path():
    """Any controls: ground path in wind minus ``w t`` is the still-air path, and airspeed,
    air heading and energy are the still air's float for float."""
    rng = np.random.default_rng(3)
    start = UavState(0.0, 0.0, V, 2.0)
    calm = _world(start)
    windy = _world(start, wind_speed_m_s=12.0, wind_from_deg=100.0)
    wind = wind_ne_m_s(12.0, math.radians(100.0))
    for _ in range(40):
        accel, bank = rng.uniform(-2, 2), rng.uniform(-0.5, 0.5)
        for _ in range(25):
            calm.advance(accel, bank)
            windy.advance(accel, bank)
        a, b = calm.uav, windy.uav
        assert (b.speed_m_s, b.heading_rad, b.bank_rad) == (a.speed_m_s, a.heading_rad,
                                                             a.bank_rad)
        assert np.abs(np.array([b.north_m - a.north_m, b.east_m - a.east_m])
                      - wind * windy.t_s).max() < 1e-9
    assert windy.battery.energy_j == calm.battery.energy_j            # power from airspeed


def test_gust_is_a_stationary_gauss_markov_process():
    """4000 independent gusts from the stationary start: spread sigma at every step whatever
    the step, correlation exp(-t / tau); in the world, over 300 seeds, the wind is the steady
    one plus a gust of spread sigma."""
    rng = np.random.default_rng(0)
    sigma = 2.0
    for dt in (2.0, 0.5):
        g0 = g = sigma * rng.standard_normal((4000, 2))
        lag = round(GUST_TAU_S / dt)
        for _ in range(lag):
            g = gust_step(g, dt, sigma, GUST_TAU_S, rng)
        assert g.std(axis=0) == pytest.approx([sigma, sigma], rel=0.05)
        rho = np.mean(g0 * g) / sigma**2
        assert rho == pytest.approx(math.exp(-lag * dt / GUST_TAU_S), abs=0.05)
    cfg = config_from_dict({"scenario": {"wind_speed_m_s": 6.0, "wind_from_deg": 90.0,
                                         "gust_sigma_m_s": 1.0}})
    winds = []
    for seed in range(300):
        w = SimWorld(cfg, seed)
        for _ in range(50):
            w.advance(0.0, 0.1)
        winds.append(w.air.wind_ne_m_s)
    assert np.mean(winds, axis=0) == pytest.approx([0.0, -6.0], abs=0.2)   # from the east
    assert np.std(winds, axis=0) == pytest.approx([1.0, 1.0], rel=0.12)


# ---- what the sim says ---------------------------------------------------------------------
@pytest.mark.parametrize("heading_deg,ground_speed", [(0.0, math.hypot(V, 8.0)),
                                                      (90.0, V + 8.0), (270.0, V - 8.0)],
                         ids=["north, crosswind", "east, tailwind", "west, headwind"])
def test_telemetry_says_airspeed_ground_velocity_heading_and_wind(heading_deg, ground_speed):
    """A westerly of 8 m/s: VFR_HUD airspeed V and the ground speed apart, heading the body's,
    the position messages' velocity over the ground, WIND from 270 at 8 m/s, as decoded."""
    h = math.radians(heading_deg)
    w = _world(UavState(10.0, 20.0, V, math.remainder(h, 2 * math.pi), 0.2),
               wind_speed_m_s=8.0, wind_from_deg=270.0)
    vn, ve = V * math.cos(h), V * math.sin(h) + 8.0
    origin = GeoOrigin(39.0, -84.0, 300.0)

    def say(name):
        (msg,) = streams.telemetry(name, w, origin, "GUIDED", 0.5, 3.0)
        return codec.decode(wire(msg))

    hud, wind, lpn, gpi, att = (say(n) for n in ("VFR_HUD", "WIND", "LOCAL_POSITION_NED",
                                                 "GLOBAL_POSITION_INT", "ATTITUDE"))
    assert hud.airspeed_m_s == pytest.approx(V, abs=1e-5)
    assert hud.groundspeed_m_s == pytest.approx(ground_speed, abs=1e-5)
    assert hud.heading_deg == heading_deg and gpi.heading_deg == heading_deg
    assert (lpn.vn_m_s, lpn.ve_m_s) == pytest.approx((vn, ve), abs=1e-5)
    assert (gpi.vn_m_s, gpi.ve_m_s) == pytest.approx((vn, ve), abs=0.006)    # cm/s
    assert att.yaw_rad == pytest.approx(math.remainder(h, 2 * math.pi), abs=1e-6)
    assert att.yawspeed_rad_s == pytest.approx(GRAVITY_M_S2 * math.tan(0.2) / V, rel=1e-6)
    assert (wind.from_deg, wind.speed_m_s, wind.speed_z_m_s) == pytest.approx((270.0, 8.0, 0.0))


def test_still_air_says_no_wind_and_equal_speeds():
    w = _world(UavState(0.0, 0.0, V, 1.0))
    origin = GeoOrigin(39.0, -84.0, 300.0)
    (hud,) = streams.telemetry("VFR_HUD", w, origin, "GUIDED", 0.5, 3.0)
    (wind,) = streams.telemetry("WIND", w, origin, "GUIDED", 0.5, 3.0)
    assert hud.airspeed == hud.groundspeed == V
    assert (wind.direction, wind.speed, wind.speed_z) == (0.0, 0.0, 0.0)
    assert "WIND" in streams.DATA_STREAMS[12]                         # EXTRA3, as ArduPlane


def test_wind_codec_round_trip_refusals_and_arduplane_s_direction():
    from pymavlink.dialects.v20 import ardupilotmega

    got = codec.decode(wire(codec.encode_wind(123.4, 7.5, -0.5)))
    assert (got.from_deg, got.speed_m_s, got.speed_z_m_s) == pytest.approx((123.4, 7.5, -0.5))
    assert codec.encode_wind(-90.0, 3.0).direction == 270.0            # sent in [0, 360)
    # ArduPilot sends atan2(-w_e, -w_n) in (-180, 180]: read in [0, 360)
    theirs = ardupilotmega.MAVLink_wind_message(-90.0, 3.0, 0.0)
    assert codec.decode(wire(theirs)).from_deg == 270.0
    peer = ardupilotmega.MAVLink(None).parse_buffer(
        codec.encode_wind(10.0, 4.0).pack(fovtrack.MAVLink(None, 1, 1)))
    assert peer[0].get_type() == "WIND" and peer[0].speed == pytest.approx(4.0)
    for bad in (ardupilotmega.MAVLink_wind_message(float("nan"), 1.0, 0.0),
                ardupilotmega.MAVLink_wind_message(10.0, -1.0, 0.0),
                ardupilotmega.MAVLink_wind_message(400.0, 1.0, 0.0)):
        with pytest.raises(FieldError, match="^WIND"):
            codec.decode(wire(bad))
    with pytest.raises(FieldError):
        codec.encode_wind(10.0, float("inf"))


@pytest.mark.scenario
def test_sim_vehicle_over_the_wire_says_the_wind_it_flies_in():
    """A 30 s mission over the loopback wire in 8 m/s from a random direction: a ground
    station hears WIND with the world's wind, and its own estimate from what it hears (ground
    velocity of LOCAL_POSITION_NED minus VFR_HUD's airspeed along ATTITUDE's yaw, paired on
    one tick) agrees with it; the ground speed is VFR_HUD's and differs from the airspeed."""
    cfg = with_overrides(default_config(), {"scenario.duration_s": 30.0,
                                            "scenario.wind_speed_m_s": 8.0,
                                            "scenario.wind_from_deg": "random"})
    heard = {"WIND": [], "pairs": []}
    last = {}

    def listen(rig):
        g = rig.watcher
        while g is not None and ((msg := g.recv(rig.wall())) is not None or g.waiting):
            if msg is None:
                continue
            mtype = msg.get_type()
            if mtype == "WIND":
                heard["WIND"].append(codec.decode(msg))
            elif mtype in ("ATTITUDE", "LOCAL_POSITION_NED"):
                last[mtype] = codec.decode(msg)
            elif mtype == "VFR_HUD" and "LOCAL_POSITION_NED" in last and "ATTITUDE" in last:
                lpn, att = last["LOCAL_POSITION_NED"], last["ATTITUDE"]
                if lpn.time_boot_s == att.time_boot_s and round(lpn.time_boot_s * 1e3) % 500 == 0:
                    heard["pairs"].append((lpn, att, codec.decode(msg)))   # one tick's

    with LoopbackSitl(cfg, 5, speedup=20.0, watch=True) as rig:
        rig.each_wait.append(listen)
        rig.fly()
        air = rig.sim.world.air
    truth = wind_ne_m_s(8.0, math.radians(air.from_deg))
    assert len(heard["WIND"]) >= 25 and len(heard["pairs"]) >= 50
    for wind in heard["WIND"]:
        assert wind.from_deg == pytest.approx(air.from_deg, abs=1e-4)
        assert wind.speed_m_s == pytest.approx(8.0, abs=1e-5)
    errors, gaps = [], []
    for lpn, att, hud in heard["pairs"]:
        est = np.array([lpn.vn_m_s - hud.airspeed_m_s * math.cos(att.yaw_rad),
                        lpn.ve_m_s - hud.airspeed_m_s * math.sin(att.yaw_rad)])
        errors.append(np.abs(est - truth).max())
        assert hud.groundspeed_m_s == pytest.approx(math.hypot(lpn.vn_m_s, lpn.ve_m_s),
                                                    abs=1e-4)
        gaps.append(abs(hud.groundspeed_m_s - hud.airspeed_m_s))
    assert max(errors) < 1e-4                                          # float32 of the wire
    assert max(gaps) > 4.0                                             # not the still air's
