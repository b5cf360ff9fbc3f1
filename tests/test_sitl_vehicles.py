"""The SITL launchers: pure parts (mode tables, ports, errors), a GcsSession against a fake
autopilot over loopback, and each real autopilot booted, flown to a 200 m loiter and stopped.

The real-autopilot tests use the builds in ``../shared`` (from the repository root). They never
skip: a missing build fails with the path and how to get one. Instance 3 of each autopilot is
reserved for these tests (instances 1-2 are for development runs on the same machine).
"""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import pytest

from bridge.codec import MSG_ID, encode_heartbeat, encode_set_message_interval
from bridge.dialect import fovtrack as mavlink
from bridge.link import Link, free_udp_port
from guidance.config import with_overrides
from guidance.sitl import default_config
from guidance.sitl_autopilot import arduplane_wind
from guidance.sitl_vehicles import SitlBinaryMissing, VehicleTimeout, px4
from guidance.sitl_vehicles import arduplane as ap
from guidance.sitl_vehicles.gcs import GcsSession, decode_bytewise
from sim_vehicle.vehicle import SimWorld

SHARED = Path(__file__).resolve().parents[2] / "shared"
ARDUPLANE_BINARY = SHARED / "ardupilot" / "arduplane"
ARDUPLANE_PARM = SHARED / "ardupilot" / "plane.parm"
PX4_DIR = SHARED / "px4"
TEST_INSTANCE = 3
ALTITUDE_M = 200.0
LOITER_S = 30.0
WALL_BUDGET_S = 90.0


# ---- pure parts ---------------------------------------------------------------------------
@pytest.mark.unit
def test_arduplane_modes_and_ports():
    assert ap.MODES["MANUAL"] == 0 and ap.MODES["FBWA"] == 5 and ap.MODES["AUTO"] == 10
    assert ap.MODES["RTL"] == 11 and ap.MODES["LOITER"] == 12
    assert ap.MODES["TAKEOFF"] == 13 and ap.MODES["GUIDED"] == 15
    assert ap.serial_ports(0) == (5760, 5762, 5763)
    assert ap.serial_ports(3) == (5790, 5792, 5793)


@pytest.mark.unit
def test_arduplane_urls_and_command(tmp_path):
    plane = ap.ArduPlaneSitl(ARDUPLANE_BINARY, ARDUPLANE_PARM, tmp_path, instance=2, speedup=10)
    assert plane.gcs_url == "tcp:127.0.0.1:5780"
    assert plane.daemon_url == "tcp:127.0.0.1:5782"
    assert plane.pose_url == "tcp:127.0.0.1:5783"
    cmd = plane._command()
    assert cmd[cmd.index("-I") + 1] == "2" and "-w" in cmd
    assert cmd[cmd.index("--speedup") + 1] == "10"
    assert cmd[cmd.index("--defaults") + 1].startswith(str(ARDUPLANE_PARM.resolve()) + ",")


@pytest.mark.unit
def test_arduplane_flies_in_the_scenario_s_wind(tmp_path):
    """SIM_WIND_SPD / SIM_WIND_DIR / SIM_WIND_TURB at boot: the scenario's wind, its
    direction the one the bundled world draws for the same seed; none in still air."""
    windy = with_overrides(default_config(), {"scenario.wind_speed_m_s": 8.0,
                                              "scenario.wind_from_deg": "random",
                                              "scenario.gust_sigma_m_s": 1.5})
    params = arduplane_wind(windy, 4)
    assert params["SIM_WIND_SPD"] == 8.0 and params["SIM_WIND_TURB"] == 1.5
    assert params["SIM_WIND_DIR"] == pytest.approx(SimWorld(windy, 4).air.from_deg, abs=1e-3)
    assert arduplane_wind(default_config(), 4) == {}
    plane = ap.ArduPlaneSitl(ARDUPLANE_BINARY, ARDUPLANE_PARM, tmp_path, instance=2,
                             params=params)
    plane._prepare()
    lines = (tmp_path / "fovtrack.parm").read_text().splitlines()
    assert "SIM_WIND_SPD 8.0" in lines and "FLTMODE_CH 0" in lines


@pytest.mark.unit
def test_px4_custom_mode_encoding():
    assert px4.custom_mode(4, 3) == 50593792               # AUTO.LOITER, seen in SITL
    assert px4.custom_mode(*px4.MODES["LOITER"]) == (4 << 16) | (3 << 24)
    assert px4.custom_mode(*px4.MODES["OFFBOARD"]) == 6 << 16
    assert px4.custom_mode(*px4.MODES["RTL"]) == (4 << 16) | (5 << 24)
    assert px4.decode_custom_mode(33816576) == (4, 2)      # AUTO.TAKEOFF
    assert px4.mode_name(50593792) == "LOITER"
    with pytest.raises(ValueError):
        px4.custom_mode(256, 0)


@pytest.mark.unit
def test_px4_ports_and_urls(tmp_path):
    ports = px4.link_ports(3)
    assert ports["gcs_local"] == 18573 and ports["gcs_remote"] == 14550
    assert ports["onboard_remote"] == 14543 and ports["payload_remote"] == 14033
    vehicle = px4.Px4Sitl(PX4_DIR, tmp_path, instance=1)
    assert vehicle.system_id == 2
    assert vehicle.gcs_url == "udpout:127.0.0.1:18571"
    assert vehicle.daemon_url == "udpin:127.0.0.1:14541"
    assert vehicle.pose_url == "udpin:127.0.0.1:14031"
    env = vehicle._env()
    assert env["PX4_SYS_AUTOSTART"] == "10041" and env["PX4_SIM_MODEL"] == "sihsim_airplane"
    assert env["PX4_PARAM_SDLOG_MODE"] == "-1"


@pytest.mark.unit
def test_missing_builds_say_where_to_get_one(tmp_path):
    with pytest.raises(SitlBinaryMissing, match=r"waf configure --board sitl && ./waf plane"):
        ap.ArduPlaneSitl(tmp_path / "nope", ARDUPLANE_PARM, tmp_path, instance=1)
    with pytest.raises(SitlBinaryMissing, match=r"make px4_sitl_default"):
        px4.Px4Sitl(tmp_path, tmp_path / "w", instance=1)
    with pytest.raises(ValueError):
        ap.ArduPlaneSitl(ARDUPLANE_BINARY, ARDUPLANE_PARM, tmp_path, instance=10)


@pytest.mark.unit
def test_bytewise_integer_params():
    import struct
    as_float = struct.unpack("<f", struct.pack("<i", 100))[0]
    assert decode_bytewise(as_float, mavlink.MAV_PARAM_TYPE_INT32) == 100


# ---- GcsSession against a fake autopilot ------------------------------------------------
class FakeAutopilot:
    """Sends HEARTBEAT / ATTITUDE / SYS_STATUS at 20x vehicle time; answers PARAM_SET and
    DO_SET_MODE the way the autopilots do (the ACK first, the heartbeat 0.5 s later)."""

    def __init__(self, port: int):
        self.link = Link(f"udpin:127.0.0.1:{port}", source_system=1, source_component=1)
        self.t_s = 0.0
        self.custom_mode = 0
        self.pending_mode: tuple[float, int] | None = None
        self.params: dict[str, float] = {"TKOFF_ALT": 50.0}
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self):
        wall0 = time.monotonic()
        while not self.stop.is_set():
            self.t_s = (time.monotonic() - wall0) * 20.0           # 20x vehicle time
            if self.pending_mode and self.t_s >= self.pending_mode[0]:
                self.custom_mode, self.pending_mode = self.pending_mode[1], None
            if self.link.peer_known:
                ms = int(self.t_s * 1000)
                for msg in (encode_heartbeat(1, 3, 0, self.custom_mode),
                            mavlink.MAVLink_attitude_message(ms, 0.1, 0.0, 0.0, 0, 0, 0),
                            mavlink.MAVLink_sys_status_message(0, 0, 0, 0, 12000, 1000, 90,
                                                               0, 0, 0, 0, 0, 0)):
                    self.link.send(msg)
            msg = self.link.recv(time.monotonic() + 0.01)
            if msg is None:
                continue
            if msg.get_type() == "PARAM_SET":
                self.params[msg.param_id] = msg.param_value
                self.link.send(mavlink.MAVLink_param_value_message(
                    msg.param_id.encode(), msg.param_value, 9, 1, 0))
            elif msg.get_type() == "COMMAND_LONG" and msg.command == 176:
                self.link.send(mavlink.MAVLink_command_ack_message(176, 0, 0, 0, 255, 190))
                self.pending_mode = (self.t_s + 0.5, int(msg.param2))

    def close(self):
        self.stop.set()
        self.thread.join(2)
        self.link.close()


@pytest.fixture
def fake_session():
    port = free_udp_port()
    fake = FakeAutopilot(port)
    session = GcsSession(f"udpout:127.0.0.1:{port}", heartbeat_hz=5).start()
    yield fake, session
    session.close()
    fake.close()


@pytest.mark.unit
def test_gcs_session_params_modes_and_trace(fake_session):
    fake, g = fake_session
    st = g.wait_until(lambda s: s.system_id == 1 and s.t_s is not None, 10, 5, "heartbeat")
    assert st.roll_rad == pytest.approx(0.1)
    assert g.set_param("TKOFF_ALT", 200) == 200 and fake.params["TKOFF_ALT"] == 200
    g.set_mode(13, vehicle_timeout_s=10, wall_backstop_s=5)   # ACK first, heartbeat later
    assert g.state().custom_mode == 13
    g.wait_vehicle_s(10.0, 5)
    st, trace = g.state(), g.trace()
    # 12 V x 10 A = 120 W over the vehicle time heard (W s -> Wh)
    assert st.energy_source == "integrated"
    assert st.energy_wh == pytest.approx(120.0 * (st.t_s - trace[0].t_s) / 3600.0, rel=0.1)
    assert len(trace) >= 10 and all(b.t_s >= a.t_s for a, b in zip(trace, trace[1:], strict=False))


@pytest.mark.unit
def test_gcs_session_wait_times_out_in_vehicle_time(fake_session):
    _fake, g = fake_session
    g.wait_until(lambda s: s.t_s is not None, 10, 5, "heartbeat")
    wall0 = time.monotonic()
    with pytest.raises(VehicleTimeout, match="never within 5 s of vehicle time"):
        g.wait_until(lambda s: False, 5.0, 30.0, "never")
    assert time.monotonic() - wall0 < 2.0          # 5 s of vehicle time at 20x


# ---- the real autopilots ------------------------------------------------------------------
def probe_link(url: str, system_id: int, want=("ATTITUDE", "GLOBAL_POSITION_INT"),
               backstop_s: float = 10.0) -> set[str]:
    """Connect as a camera (254/100), ask for ``want`` at 10 Hz once the link can send, and
    return which of ``want`` arrived from ``system_id`` within ``backstop_s`` of wall time."""
    link = Link(url, source_system=254, source_component=100)
    seen: set[str] = set()
    requested = False
    deadline = time.monotonic() + backstop_s
    try:
        while time.monotonic() < deadline and seen != set(want):
            if not requested and link.peer_known:
                link.send(encode_heartbeat(mavlink.MAV_TYPE_CAMERA, 8, 0, 0))
                for name in want:
                    link.send(encode_set_message_interval(system_id, 1, MSG_ID[name], 10))
                requested = True
            msg = link.recv(time.monotonic() + 0.1)
            if msg is not None and msg.get_srcSystem() == system_id and msg.get_type() in want:
                seen.add(msg.get_type())
    finally:
        link.close()
    return seen


def check_gone(vehicle) -> None:
    assert vehicle.proc.poll() is not None, "the SITL process is still running"
    with pytest.raises(ProcessLookupError):
        os.killpg(vehicle.proc.pid, 0)            # nothing left in its process group
    assert vehicle.ports_in_use() == []


def loiter_trace(g: GcsSession, t_at_s: float, speed_lo: float, speed_hi: float) -> list:
    """The trace of ``LOITER_S`` vehicle seconds of loiter after the takeoff reached the
    altitude (at ``t_at_s``), checked: that long, within 15 m of the altitude, the airspeed
    strictly inside (``speed_lo``, ``speed_hi``)."""
    g.wait_vehicle_s(LOITER_S, 60)
    trace = g.trace(since_t_s=t_at_s + 0.5)      # after the sample that showed it there
    assert trace[-1].t_s - trace[0].t_s >= LOITER_S - 2
    alts = [s.altitude_m for s in trace]
    speeds = [s.airspeed_m_s for s in trace]
    assert min(alts) > ALTITUDE_M - 15 and max(alts) < ALTITUDE_M + 15, (min(alts), max(alts))
    assert min(speeds) > speed_lo and max(speeds) < speed_hi, (min(speeds), max(speeds))
    return trace


def pose_links_then_rtl(vehicle, sysid: int) -> None:
    """The camera's and the daemon's links both carry the pose; then RTL, and it is taken."""
    for url in (vehicle.pose_url, vehicle.daemon_url):
        assert probe_link(url, sysid) == {"ATTITUDE", "GLOBAL_POSITION_INT"}, url
    vehicle.rtl()
    assert vehicle.mode_name() == "RTL"


@pytest.mark.autopilot                 # a real autopilot's process: with the others
def test_arduplane_takeoff_loiter_rtl(tmp_path):
    wall0 = time.monotonic()
    plane = ap.ArduPlaneSitl(ARDUPLANE_BINARY, ARDUPLANE_PARM, tmp_path / "arduplane",
                             instance=TEST_INSTANCE, speedup=10)
    try:
        plane.start()
        t_at_s = plane.takeoff(ALTITUDE_M, airspeed_min_m_s=16, airspeed_max_m_s=25,
                               cruise_m_s=20)
        g = plane.gcs
        assert g.get_param("FLTMODE_CH") == 0            # RC channel 8 selects no mode
        trace = loiter_trace(g, t_at_s, 16 - 2, 25 + 2)
        assert all(s.armed for s in trace)
        assert trace[-1].energy_wh > 0
        pose_links_then_rtl(plane, g.target_system)
    finally:
        plane.stop()
    check_gone(plane)
    assert time.monotonic() - wall0 < WALL_BUDGET_S


@pytest.mark.autopilot                 # a real autopilot's process: with the others
def test_px4_takeoff_loiter_rtl(tmp_path):
    wall0 = time.monotonic()
    vehicle = px4.Px4Sitl(PX4_DIR, tmp_path / "px4", instance=TEST_INSTANCE, speed_factor=10)
    try:
        vehicle.start()
        g = vehicle.gcs
        airspeed_min = g.get_param("FW_AIRSPD_MIN")
        airspeed_max = g.get_param("FW_AIRSPD_MAX")
        t_at_s = vehicle.takeoff(ALTITUDE_M)
        # it loiters near FW_AIRSPD_MIN (10 m/s), below FW_AIRSPD_TRIM (15)
        trace = loiter_trace(g, t_at_s, airspeed_min - 2.5, airspeed_max + 2)
        modes = {px4.mode_name(s.custom_mode) for s in trace}
        assert all(s.armed for s in trace) and modes == {"LOITER"}, modes
        assert not any(math.isnan(s.roll_rad) for s in trace)
        pose_links_then_rtl(vehicle, vehicle.system_id)   # camera's: payload, 14030 + N
    finally:
        vehicle.stop()
    check_gone(vehicle)
    assert time.monotonic() - wall0 < WALL_BUDGET_S
