"""Faults at the sim vehicle's door, while the daemon flies it.

- signing on (both processes keyed with ``--signing-key``, over loopback UDP): unsigned and
  wrongly signed commands injected on a second output are rejected and counted, and the
  vehicle flies on under the signed daemon;
- commands with NaN or out-of-range fields (and garbage) on a second output are rejected and
  counted, and the vehicle flies on (in process: ``tests/loopback_sitl.py``).
"""

from __future__ import annotations

import socket
import time

import numpy as np
import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import (
    LOCALHOST,
    fly_while,
    measured_mission,
    start_daemon,
    start_sim,
    write_config,
    write_cue,
)

from bridge.dialect import fovtrack
from bridge.link import free_udp_port
from bridge.signing import key_from_passphrase, wall_timestamp
from guidance.config import with_overrides
from guidance.sitl import summarise

pytestmark = pytest.mark.scenario

PASSPHRASE = "fovtrack sitl test"


def _pack(msg, key: bytes | None = None, compid: int = 191) -> bytes:
    mav = fovtrack.MAVLink(None, srcSystem=1, srcComponent=compid)
    if key is not None:
        mav.signing.secret_key = key
        mav.signing.sign_outgoing = True
        mav.signing.timestamp = wall_timestamp(time.time())
    return bytes(msg.pack(mav))


def _attitude_target(bank_rad=0.5, thrust=0.5, q=None, rate=0.0):
    import math

    q = q or [math.cos(bank_rad / 2), math.sin(bank_rad / 2), 0.0, 0.0]
    return fovtrack.MAVLink_set_attitude_target_message(1000, 1, 1, 134, q, rate, 0.0, 0.0,
                                                        thrust)


def _loiter_command():
    return fovtrack.MAVLink_command_long_message(1, 1, 176, 0, 1, 12, 0, 0, 0, 0, 0)


def _fly_with_injector(tmp_path, datagrams, *, signing: bool, duration_s=40.0):
    cfg = with_overrides(measured_mission(), {"scenario.duration_s": duration_s})
    cfg_path, cue = write_config(tmp_path, cfg), write_cue(tmp_path, cfg, 0)
    extra = ()
    if signing:
        key_file = tmp_path / "key.txt"
        key_file.write_text(PASSPHRASE + "\n")
        extra = ("--signing-key", key_file)
    port, inj = free_udp_port(), free_udp_port()
    daemon = start_daemon(tmp_path, cfg_path, f"udpin:{LOCALHOST}:{port}", cue=cue, extra=extra)
    sim = start_sim(tmp_path, cfg_path, f"udpout:{LOCALHOST}:{port}", speedup=20.0,
                    duration_s=duration_s, outs=(f"udpin:{LOCALHOST}:{inj}",), extra=extra)
    sent = [0]

    def inject(stop):
        end = time.monotonic() + 60.0
        while "flying" not in sim.text() and time.monotonic() < end:
            time.sleep(0.05)                   # from when the sim listens ...
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            while not stop.is_set() and time.monotonic() < end \
                    and "stopped at" not in sim.text():     # ... until it stops
                for d in datagrams():
                    s.sendto(d, (LOCALHOST, inj))
                    sent[0] += 1
                time.sleep(0.01)

    fly_while(sim, daemon, inject)
    return sim, daemon, sent[0]


def test_signing_rejects_unsigned_and_wrongly_signed_commands(tmp_path):
    wrong = key_from_passphrase("not the key")

    def datagrams():
        return [_pack(_attitude_target(0.5)), _pack(_loiter_command()),              # unsigned
                _pack(_attitude_target(0.5), key=wrong), _pack(_loiter_command(), key=wrong)]

    sim, daemon, sent = _fly_with_injector(tmp_path, datagrams, signing=True)
    s, d = sim.data()["summary"], daemon.data()["summary"]
    inj_link, inj_signing = s["links"][1], s["signing"][1]
    assert sent > 400
    assert inj_link["bad_signature"] >= 0.8 * sent             # all refused (a few in flight)
    assert inj_signing["rejected_unsigned"] >= 0.4 * sent
    assert inj_signing["rejected_bad_signature"] >= 0.4 * sent
    assert inj_link["accepted"] == 0
    # the vehicle flies on: never in LOITER, every accepted target is the daemon's
    assert s["mode"] == "GUIDED" and s["loiter_entries"] == 0 and "176" not in s["commands"]
    assert s["targets_accepted"] >= 0.95 * d["commands_sent"]
    assert s["signing"][0]["good_signatures"] > 300 and s["signing"][0]["rejected"] == 0
    assert d["signing"]["good_signatures"] > 500 and d["signing"]["rejected"] == 0
    summary = summarise(sim.data(), daemon.data(), 20.0)
    assert summary["plans"] == 10 and summary["all_observed"]


def test_bad_command_fields_are_rejected_and_counted():
    rng = np.random.default_rng(3)
    nan = float("nan")

    def datagrams():
        return [_pack(_attitude_target(0.5, thrust=nan)),                  # NaN thrust
                _pack(_attitude_target(0.5, thrust=1.5)),                  # out of range
                _pack(_attitude_target(q=[2.0, 0.0, 0.0, 0.0])),           # not a unit q
                _pack(_attitude_target(0.5, rate=nan)),                    # NaN body rate
                rng.bytes(40)]                                              # garbage

    sent, next_wall = [0], [0.0]

    def inject(rig):                 # on the sim's second output, 5 every 10 ms of wall time
        if rig.sim is None or rig.sim.started_wall is None:
            return                   # from when the sim flies ...
        while rig.wall() >= next_wall[0]:
            for d in datagrams():
                rig.out.inbox.put(d)
                sent[0] += 1
            next_wall[0] = max(next_wall[0], rig.wall()) + 0.01

    cfg = with_overrides(measured_mission(), {"scenario.duration_s": 40.0})
    with LoopbackSitl(cfg, 0, speedup=20.0, watch=True) as rig:
        rig.each_wait.append(inject)
        rig.fly()                    # ... until it stops
    sim, daemon = rig.sim_record(), rig.daemon_record()
    s = sim["summary"]
    assert sent[0] > 400
    assert s["rejected_fields"]["SET_ATTITUDE_TARGET"] >= 0.65 * sent[0]   # four in five
    assert s["links"][1]["bad_data"] > 0
    assert s["loiter_entries"] == 0 and "rejected SET_ATTITUDE_TARGET" in rig.text("sim-vehicle")
    summary = summarise(sim, daemon, 20.0)
    assert summary["plans"] == 10 and summary["all_observed"] and summary["error_m_mean"] < 20
