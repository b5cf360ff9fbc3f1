"""sim-vehicle's telemetry rates are per link, as ArduPilot's are per MAVLink channel.

A ground station on ``--out`` that stops LOCAL_POSITION_NED and ATTITUDE
(MAV_CMD_SET_MESSAGE_INTERVAL with -1) or asks for its own rates (REQUEST_DATA_STREAM, as
MAVProxy does on connecting) changes what its own link gets, never what the daemon's link gets.
The server runs in process on a ``bridge.loopback`` net whose clock moves only when the sim waits.
"""

from __future__ import annotations

from collections import Counter

import pytest

from bridge import codec
from bridge.loopback import LoopbackNet
from guidance.config import config_from_dict
from sim_vehicle.server import SimServer, SimSettings
from sim_vehicle.streams import DATA_STREAMS, DEFAULT_PERIOD_US, StreamRates

pytestmark = pytest.mark.unit

LOCAL, ATT, GLOBAL = "LOCAL_POSITION_NED", "ATTITUDE", "GLOBAL_POSITION_INT"
TICK_US = 20_000


def _due(rates: StreamRates, name: str, seconds: float) -> int:
    """How many times ``name`` is due in ``seconds`` of 50 Hz ticks."""
    return sum(rates.due(name, i * TICK_US) for i in range(round(seconds * 1e6 / TICK_US)))


# ---- the schedule alone ---------------------------------------------------------------------
def test_set_interval_stops_restores_and_caps_at_the_tick():
    r = StreamRates()
    assert _due(r, ATT, 2.0) == 40                                     # 20 Hz by default
    r.set_interval(ATT, -1)
    assert _due(r, ATT, 2.0) == 0
    r.set_interval(ATT, 0)                                             # 0: the default again
    assert r.period_us[ATT] == DEFAULT_PERIOD_US[ATT]
    r = StreamRates()
    r.set_interval(LOCAL, 1_000)                                       # 1 kHz asked: 50 Hz
    assert _due(r, LOCAL, 2.0) == 100


def test_data_streams_set_their_groups_and_all_of_them():
    r = StreamRates()
    assert r.set_data_stream(6, 2, True)                               # POSITION at 2 Hz
    assert (_due(r, GLOBAL, 5.0), _due(r, LOCAL, 5.0), _due(r, ATT, 5.0)) == (10, 10, 100)
    assert r.set_data_stream(10, 0, True)                              # EXTRA1 at 0 Hz: off
    assert r.period_us[ATT] is None
    assert r.set_data_stream(0, 4, True)                               # ALL at 4 Hz
    grouped = {n for names in DATA_STREAMS.values() for n in names}
    assert {n for n, p in r.period_us.items() if p == 250_000} == grouped
    assert r.period_us["HEARTBEAT"] == DEFAULT_PERIOD_US["HEARTBEAT"]  # in no group
    assert r.set_data_stream(0, 4, False)                              # stop_start 0: all off
    assert all(r.period_us[n] is None for n in grouped)
    assert not r.set_data_stream(3, 4, True)                           # RC_CHANNELS: none here


# ---- the server, two links ------------------------------------------------------------------
class _Rig:
    """The sim on a primary link (the daemon's peer) and one ``--out`` (a ground station's)."""

    def __init__(self):
        self.wall_s = 0.0
        net = LoopbackNet(self.clock, on_wait=self._wait)
        kw = {"source_system": 1, "source_component": codec.MAV_COMP_ID_AUTOPILOT1,
              "clock": self.clock}
        primary, out = net.link(name="vehicle", **kw), net.link(name="out", **kw)
        self.daemon = net.link(name="daemon", source_system=1, clock=self.clock,
                               source_component=codec.MAV_COMP_ID_ONBOARD_COMPUTER)
        self.gcs = net.link(name="gcs", source_system=255, source_component=190,
                            clock=self.clock)
        net.join(primary, self.daemon)
        net.join(out, self.gcs)
        cfg = config_from_dict({"scenario": {"duration_s": 10.0}})
        self.sim = SimServer(cfg, 0, primary, outs=(out,), clock=self.clock,
                             settings=SimSettings(duration_s=4.0, start="now"))

    def clock(self) -> float:
        return self.wall_s

    def _wait(self, timeout_s: float) -> None:
        self.wall_s += timeout_s

    def fly(self) -> tuple[Counter, Counter]:
        """Fly the 4 s; the message types each peer got, with their counts."""
        self.sim.run()
        return self._got(self.daemon), self._got(self.gcs)

    def _got(self, link) -> Counter:
        return Counter(m.get_type() for m in iter(lambda: link.recv(self.clock()), None))


def test_a_ground_station_stopping_streams_stops_them_on_its_own_link_only():
    rig = _Rig()
    for name in (LOCAL, ATT):                       # before the first tick: none ever sent it
        rig.gcs.send(codec.encode_set_message_interval(1, 1, codec.MSG_ID[name], None))
    daemon, gcs = rig.fly()
    assert (daemon[LOCAL], daemon[ATT], daemon[GLOBAL]) == (40, 80, 40)       # 10, 20, 10 Hz
    assert (gcs[LOCAL], gcs[ATT], gcs[GLOBAL]) == (0, 0, 40)
    assert gcs["COMMAND_ACK"] == 2 and daemon["COMMAND_ACK"] == 0
    print(f"issue 10 case 1: GCS on --out stops {LOCAL}+{ATT}, 4 s: daemon's link got "
          f"{daemon[LOCAL]}/{daemon[ATT]}/{daemon[GLOBAL]} LOCAL/ATT/GLOBAL (10/20/10 Hz), the "
          f"GCS's link {gcs[LOCAL]}/{gcs[ATT]}/{gcs[GLOBAL]}")


def test_request_data_stream_sets_the_rates_of_its_own_link():
    rig = _Rig()
    rig.gcs.send(codec.encode_request_data_stream(1, 1, 0, 2))              # ALL at 2 Hz
    rig.daemon.send(codec.encode_request_data_stream(1, 1, 10, 0, start=False))  # EXTRA1 off
    daemon, gcs = rig.fly()
    assert (gcs[LOCAL], gcs[ATT], gcs["VFR_HUD"], gcs["HEARTBEAT"]) == (8, 8, 8, 4)
    assert (daemon[LOCAL], daemon[ATT], daemon["VFR_HUD"]) == (40, 0, 16)
    assert rig.sim.counters.handshakes["REQUEST_DATA_STREAM"] == 2
