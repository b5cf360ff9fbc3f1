"""The sim vehicle looks like a vehicle to a ground station (pymavlink as MAVProxy uses it).

The ground station runs in its own interpreter with stock pymavlink and the common dialect,
as a GCS would: no code of ours on its side.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from sitl_support import LOCALHOST, env, start_sim, write_config

from bridge.link import free_udp_port
from guidance.config import config_from_dict

pytestmark = pytest.mark.scenario

GCS = r"""
import json, sys, time
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mav

port = int(sys.argv[1])
m = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                               source_component=190, dialect="common")
out = {}
hb = m.wait_heartbeat(timeout=20)
out["waiting"] = None if hb is None else [hb.base_mode, hb.system_status]
m.mav.heartbeat_send(mav.MAV_TYPE_GCS, mav.MAV_AUTOPILOT_INVALID, 0, 0, 0)   # starts the clock
hb = None
end = time.time() + 10
while time.time() < end and (hb is None or hb.system_status != mav.MAV_STATE_ACTIVE):
    hb = m.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5)
    hb = hb if hb is not None and hb.get_srcComponent() == 1 else None
out["heartbeat"] = None if hb is None else [hb.type, hb.autopilot, hb.base_mode, hb.custom_mode,
                                            m.target_system]

def collect(types, seconds):
    got, end = {}, time.time() + seconds
    while time.time() < end:
        msg = m.recv_match(type=types, blocking=True, timeout=0.2)
        if msg is not None:
            got.setdefault(msg.get_type(), []).append(msg)
    return got

m.mav.param_request_list_send(1, 1)
got = collect(["PARAM_VALUE"], 1.5)
params = got.get("PARAM_VALUE", [])
out["params"] = sorted({p.param_id for p in params})
out["param_count"] = params[0].param_count if params else None
m.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0)
m.mav.mission_request_list_send(1, 1, mav.MAV_MISSION_TYPE_MISSION)
m.mav.command_long_send(1, 1, mav.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 100000, 0, 0, 0, 0, 0)
m.mav.command_long_send(1, 1, mav.MAV_CMD_DO_FENCE_ENABLE, 0, 1, 0, 0, 0, 0, 0, 0)
got = collect(["AUTOPILOT_VERSION", "COMMAND_ACK", "MISSION_COUNT", "ATTITUDE",
               "GLOBAL_POSITION_INT", "BATTERY_STATUS", "SYS_STATUS", "VFR_HUD",
               "LOCAL_POSITION_NED", "HOME_POSITION", "SYSTEM_TIME"], 3.0)
out["acks"] = sorted({(a.command, a.result) for a in got.get("COMMAND_ACK", [])})
av = got.get("AUTOPILOT_VERSION", [])
out["autopilot_version"] = None if not av else av[0].capabilities
mc = got.get("MISSION_COUNT", [])
out["mission_count"] = None if not mc else [mc[0].count, mc[0].target_system]
out["counts"] = {k: len(v) for k, v in got.items()}
g = got.get("GLOBAL_POSITION_INT", [None])[-1]
out["position"] = None if g is None else [g.lat * 1e-7, g.lon * 1e-7, g.relative_alt * 1e-3]
a = got.get("ATTITUDE", [None])[-1]
out["attitude"] = None if a is None else [a.roll, a.yaw, a.time_boot_ms]
b = got.get("BATTERY_STATUS", [None])[-1]
out["battery"] = None if b is None else [b.energy_consumed, b.current_battery,
                                         b.current_consumed, b.voltages[0]]
print(json.dumps(out))
"""


def test_a_ground_station_sees_a_fixed_wing_and_gets_answers(tmp_path):
    cfg = config_from_dict({"scenario": {"duration_s": 120.0}})
    port = free_udp_port()
    sim = start_sim(tmp_path, write_config(tmp_path, cfg), f"udpout:{LOCALHOST}:{port}",
                    speedup=4.0, duration_s=120.0, start="any")
    try:
        res = subprocess.run([sys.executable, "-c", GCS, str(port)], capture_output=True,
                             text=True, timeout=60, env=env())
    finally:
        sim.stop()
    assert res.returncode == 0, res.stderr[-2000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    mav_type, autopilot, base_mode, custom_mode, sysid = out["heartbeat"]
    assert (mav_type, autopilot, sysid) == (1, 3, 1)          # FIXED_WING, ArduPilot, sysid 1
    assert base_mode & 128 and custom_mode == 15               # armed, GUIDED
    assert not out["waiting"][0] & 128 and out["waiting"][1] == 3   # before: disarmed, STANDBY
    assert out["param_count"] == len(out["params"]) >= 1 and "GUIDED_TIMEOUT" in out["params"]
    assert out["autopilot_version"] is not None and out["autopilot_version"] & 8192  # MAVLINK2
    assert out["mission_count"] == [0, 255]                    # an empty mission, to us
    acks = dict(out["acks"])
    assert acks[512] == 0 and acks[511] == 0                   # accepted
    assert acks[207] == 3                                       # fence: UNSUPPORTED, but acked
    lat, lon, rel_alt = out["position"]
    assert abs(lat - 39.0) < 0.05 and abs(lon + 84.0) < 0.05 and rel_alt == pytest.approx(500.0)
    assert out["attitude"][2] > 0                               # the clock started on our heartbeat
    energy_hj, current_ca, consumed_mah, volts_mv = out["battery"]
    assert energy_hj >= 0 and current_ca > 500 and volts_mv == 14800   # ~7 A at 14.8 V
    for t in ("ATTITUDE", "GLOBAL_POSITION_INT", "BATTERY_STATUS", "VFR_HUD", "SYS_STATUS",
              "LOCAL_POSITION_NED"):
        assert out["counts"].get(t, 0) > 0, t
    assert "flying" in sim.text()
