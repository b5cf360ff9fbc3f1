"""Issue 10, rogue clocks and lateness: one clock source per vehicle with a plausibility gate,
reboots only on evidence, the tracker carried over a reboot, and lateness with the link's
delay in it.

The pure pieces (``bridge.clock.VehicleClock`` gated, ``guidance.vehicle_time.VehicleTime``,
``GuidanceController.resume``) against closed forms; then the cases as they were found, in
process (``tests/loopback_sitl.py``), each against a clean run of the same mission: what the
rogue messages may not change is the plans.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from loopback_sitl import LoopbackSitl
from sitl_support import measured_mission

from bridge.clock import VehicleClock
from bridge.dialect import fovtrack
from bridge.loopback import Faults
from guidance.config import with_overrides
from guidance.controller import GuidanceController
from guidance.sitl import summarise
from guidance.vehicle_time import MAX_AHEAD_S, VehicleTime
from sim_vehicle.vehicle import SimWorld

SPEEDUP = 20.0


def _gated() -> VehicleClock:
    return VehicleClock(reboot_jump_s=1.0, max_ahead_s=MAX_AHEAD_S)


def _feed(c: VehicleClock, stamps) -> list:
    return [c.update(s) for s in stamps]


# ---- the gate -------------------------------------------------------------------------------
@pytest.mark.unit
def test_one_stamp_an_hour_ahead_and_one_at_zero_move_nothing():
    c = _gated()
    _feed(c, np.arange(0.0, 40.0, 0.05))
    ahead = c.update(40.0 + 3600.0)
    assert ahead.held and c.now_s == pytest.approx(39.95)
    after = _feed(c, np.arange(40.0, 41.0, 0.05))            # the vehicle's clock runs on
    zero = c.update(0.0)
    assert zero.held and not zero.rebooted
    _feed(c, np.arange(41.0, 42.0, 0.05))
    assert not any(r.held or r.rebooted for r in after)
    assert c.now_s == pytest.approx(41.95) and c.reboots == 0 and c.jumps == 0
    assert c.held == 2 and c.rejected == 2
    print(f"issue 10 case 2: gate, 20 Hz stamps, one +3600 s then one at 0: held {c.held}, "
          f"rejected {c.rejected}, reboots {c.reboots}, jumps {c.jumps}, clock at {c.now_s:.2f} s "
          f"(the vehicle's 41.95 s)")


@pytest.mark.unit
def test_a_second_clock_30_s_behind_is_never_a_reboot():
    """The case as found (19 reboots in 100 s): even from the autopilot's own component, a
    second clock that runs on beside the first is not a reboot."""
    c = _gated()
    for k in range(100 * 20):                                 # 100 s at 20 Hz
        t = 40.0 + 0.05 * k
        c.update(t)
        if k % 20 == 10:
            c.update(t - 30.0)                                # its own clock, 1 Hz
    assert c.reboots == 0 and c.jumps == 0 and c.held == 100
    assert c.now_s == pytest.approx(40.0 + 0.05 * 1999)
    print(f"issue 10 case 2: gate, 100 s at 20 Hz plus a 1 Hz clock 30 s behind: reboots "
          f"{c.reboots}, jumps {c.jumps}, stamps held {c.held} of 100, clock at {c.now_s:.2f} s")


@pytest.mark.unit
def test_a_real_reboot_and_a_blackout_are_confirmed_by_their_next_stamp():
    c = _gated()
    _feed(c, np.arange(0.0, 100.0, 0.05))
    first = c.update(0.2)                                     # the new boot's first stamp
    assert first.held and not first.rebooted
    second = c.update(0.25)
    assert second.rebooted and second.t_s == pytest.approx(99.95) and c.reboots == 1
    assert c.update(1.25).t_s == pytest.approx(100.95)        # one timeline, on from there
    # a 25 s blackout: the first stamp after it waits for the next, then the timeline jumps
    assert c.update(26.25).held and c.now_s == pytest.approx(100.95)
    r = c.update(26.3)
    assert not r.held and r.t_s == pytest.approx(126.0) and c.jumps == 1
    # wraps and small reordering pass the gate as they are
    w = _gated()
    w.update(2**32 / 1000 - 2.0)
    assert not w.update(1.0).held and w.update(0.7).t_s == pytest.approx(2**32 / 1000 + 0.7)


@pytest.mark.unit
def test_an_ungated_clock_is_as_before():
    c = VehicleClock()
    c.update(40.0)
    assert c.update(3640.0).t_s == 3640.0 and c.update(0.0).rebooted
    with pytest.raises(ValueError):
        VehicleClock(max_ahead_s=0.0)


# ---- lateness: TIMESYNC anchors a command's arrival ----------------------------------------
@pytest.mark.unit
@pytest.mark.parametrize("down_s, up_s", [(1.5, 0.0), (0.0, 1.5), (0.4, 0.9)])
def test_command_anchor_is_the_arrival_time_whatever_the_split(down_s, up_s):
    """The vehicle's clock runs at 20x from wall 1000 s; stamps reach the daemon ``down_s``
    (vehicle s) late, commands reach the vehicle ``up_s`` late. A command sent at wall ``w``
    arrives at vehicle time ``20 (w - 1000) + up_s``: what the anchor must give."""
    rate, w0 = 20.0, 1000.0
    vt = VehicleTime(stale_after_s=1.5)
    v_at = lambda w: rate * (w - w0)                      # noqa: E731  vehicle time at wall w
    for k in range(200):                                  # 10 s of vehicle time at 20 Hz
        v = 0.05 * k + 5.0
        vt.stamp(v, w0 + (v + down_s) / rate)             # arrives down_s later
    w_req = w0 + 9.0 / rate                               # a request sent at vehicle 9 s
    tc1 = v_at(w_req) + up_s                              # when it reached the vehicle
    w_back = w_req + (up_s + down_s) / rate
    assert vt.synced(tc1, w_req, w_back)
    w_cmd = w0 + 15.2 / rate
    w_a, v_a = vt.command_anchor(w_cmd)
    assert v_a + (w_cmd - w_a) * vt.rate.rate == pytest.approx(v_at(w_cmd) + up_s, abs=1e-6)
    assert vt.link_delay_s == pytest.approx(up_s + down_s)
    # an answer that cannot be ours: from the future, or far off the vehicle's clock
    assert not vt.synced(tc1, w_back + 1.0, w_back)
    assert not vt.synced(tc1 + 60.0, w_req, w_back)


# ---- the tracker over a reboot --------------------------------------------------------------
@pytest.mark.unit
def test_resume_carries_the_belief_over_the_time_away():
    cfg = _cfg(40.0)
    ctl = GuidanceController(cfg, SimWorld(cfg, 0).prior())
    ctl.start(0.0)
    ctl.tracker.means[0] = [100.0, -50.0, 3.0, 4.0]
    before = ctl.tracker.predicted(40.0 + 7.5)
    ctl.resume(40.0, away_s=7.5)
    assert ctl.restarts == 1 and ctl.tracker.t_s == 40.0 and ctl.next_plan_s == 40.0
    np.testing.assert_allclose(ctl.tracker.means, before[0])
    np.testing.assert_allclose(ctl.tracker.covs, before[1])
    # from its time 0 to 40 s and the 7.5 s away: x = x0 + v t
    np.testing.assert_allclose(ctl.tracker.means[0, :2], [100.0 + 3.0 * 47.5, -50.0 + 4.0 * 47.5])


# ---- in process ----------------------------------------------------------------------------
def _cfg(duration_s):
    return with_overrides(measured_mission(), {"scenario.duration_s": duration_s,
                                             "scenario.n_targets": 1})


def _pack(msg, compid) -> bytes:
    return bytes(msg.pack(fovtrack.MAVLink(None, srcSystem=1, srcComponent=compid)))


def _fly(duration_s, **kw) -> LoopbackSitl:
    with LoopbackSitl(_cfg(duration_s), 0, speedup=SPEEDUP, **kw) as rig:
        rig.fly()
    return rig


@pytest.fixture(scope="module")
def clean_60s():
    return _fly(60.0).daemon_record()


def _plans(rec) -> list:
    return [(p["t_s"], p["uav"], p["controls"]) for p in rec["plans"]]


@pytest.mark.scenario
def test_another_component_s_clock_30_s_behind_changes_nothing(clean_60s):
    """Before: 106 reboots (tracker restarts) in 105 s, 735 plans skipped, 710 m mean error."""
    nxt, sent = [5.0], [0]

    def rogue(rig):                                     # component 2 of system 1, 1 Hz
        t = rig.vehicle_t_s
        if t >= nxt[0]:
            nxt[0] += 1.0
            sent[0] += 1
            ms = max(int((t - 30.0) * 1000), 0)
            rig.daemon_link.inbox.put(_pack(fovtrack.MAVLink_system_time_message(0, ms), 2))

    with LoopbackSitl(_cfg(60.0), 0, speedup=SPEEDUP) as rig:
        rig.each_wait.append(rogue)
        rig.fly()
    rec = rig.daemon_record()
    d = rec["summary"]
    assert d["clock"]["reboots"] == 0 and d["tracker_restarts"] == 0 and d["skipped_plans"] == 0
    assert sent[0] > 50 and d["other_component"] == {2: sent[0]}
    assert _plans(rec) == _plans(clean_60s)
    assert "SYSTEM_TIME from component 2" in rig.text("guidance")
    print(f"issue 10 case 2: component 2's SYSTEM_TIME 30 s behind, 1 Hz from 5 s (60 s, "
          f"{sent[0]} sent): reboots {d['clock']['reboots']}, tracker restarts "
          f"{d['tracker_restarts']}, skipped plans {d['skipped_plans']}, ignored "
          f"{d['other_component']}, {len(rec['plans'])} plans == the clean run's")


@pytest.mark.scenario
def test_one_attitude_an_hour_ahead_then_one_at_zero_changes_nothing(clean_60s):
    """Before: the timeline moved 3,600 s ahead for good (911 plans skipped), 2 reboots."""
    def inject(stamp_ms):
        att = fovtrack.MAVLink_attitude_message(stamp_ms, 0.1, 0.0, 0.5, 0.0, 0.0, 0.0)
        return lambda rig: rig.daemon_link.inbox.put(_pack(att, 1))

    with LoopbackSitl(_cfg(60.0), 0, speedup=SPEEDUP) as rig:
        rig.at(30.0, inject(30_000 + 3_600_000))
        rig.at(30.5, inject(0))
        rig.fly()
    rec = rig.daemon_record()
    d = rec["summary"]
    assert d["clock"] == {"reboots": 0, "reordered": 0, "held": 2, "jumps": 0, "rejected": 2}
    assert d["tracker_restarts"] == 0 and d["skipped_plans"] == 0
    assert _plans(rec) == _plans(clean_60s)
    assert rec["plans"][-1]["t_s"] < 60.0
    print(f"issue 10 case 2: one ATTITUDE stamped +3600 s at 30 s, one at 0 at 30.5 s (60 s): "
          f"clock {d['clock']}, tracker restarts {d['tracker_restarts']}, skipped plans "
          f"{d['skipped_plans']}, last plan at {rec['plans'][-1]['t_s']:.1f} s, "
          f"{len(rec['plans'])} plans == the clean run's")


def _reboot_stamps_at(rig, t_reboot_s: float) -> None:
    """From vehicle time ``t_reboot_s`` on, every stamp into the daemon counts from 0 again (the
    vehicle rebooted) while the world flies on: re-packed with the same ids and sequence."""
    parser = fovtrack.MAVLink(None)
    put = rig.daemon_link.inbox.put
    scale = {"time_boot_ms": 1e3, "time_usec": 1e6, "tc1": 1e9}

    def shifted(frame: bytes) -> None:
        msg = parser.parse_char(frame)
        for name, per_s in scale.items():
            v = getattr(msg, name, 0) if msg is not None else 0
            if v and v / per_s >= t_reboot_s:
                setattr(msg, name, type(v)(round(v - t_reboot_s * per_s)))
                mav = fovtrack.MAVLink(None, msg.get_srcSystem(), msg.get_srcComponent())
                mav.seq = msg.get_seq()
                frame = bytes(msg.pack(mav))
        put(frame)

    rig.daemon_link.inbox.put = shifted


@pytest.mark.scenario
def test_after_a_reboot_the_tracker_goes_on_from_its_belief_not_the_cue():
    """Before: the tracker restarted from the t = 0 cue, 400 m behind the target by then."""
    cfg = _cfg(70.0)
    starts = []                             # (t_s, the track's position) at each (re)start
    with LoopbackSitl(cfg, 0, speedup=SPEEDUP) as rig:
        rig.boot_sim(70.0)
        _reboot_stamps_at(rig, 40.0)
        daemon, start = rig.daemon, rig.daemon._start_mission

        def recording(t_s, *args, **kw):
            start(t_s, *args, **kw)
            starts.append((t_s, daemon.ctl.tracker.means[0, :2].copy()))

        daemon._start_mission = recording
        rig.sim.run()
    sim, rec = rig.sim_record(), rig.daemon_record()
    d = rec["summary"]
    assert d["clock"]["reboots"] == 1 and d["tracker_restarts"] == 1
    assert "rebooted" in rig.text("guidance")
    truth = {round(s["t_s"], 3): np.array(s["targets"])[0, :2] for s in sim["steps"]}
    # the track the moment the tracker restarts (before any frame of the new boot): where
    # the target is, not where the cue put it 40 s ago
    (_, first), (t_restart, track) = starts
    cue = SimWorld(cfg, 0).prior().means[0, :2]
    assert 39.9 <= t_restart <= 40.0
    assert np.linalg.norm(track - truth[40.0]) < 30.0 < 300.0 < np.linalg.norm(track - cue)
    samples = rec["samples"]
    restart = next(i for i in range(1, len(samples))
                   if samples[i]["boot_s"] < samples[i - 1]["boot_s"])
    assert samples[restart]["boot_s"] == pytest.approx(0.0, abs=0.1)
    # the estimate just after the restart is the one just before, carried on (10 m/s)
    before, after = (np.array(samples[i]["means"][0]) for i in (restart - 1, restart))
    assert np.linalg.norm(after - before) < 20.0
    assert np.linalg.norm(after - cue) > 300.0
    # and tracking goes on: every error after the reboot as small as before it
    t_boot0 = samples[restart]["t_s"] - samples[restart]["boot_s"]
    errs = [np.linalg.norm(np.array(s["means"][0]) - truth[round(s["boot_s"] + 40.0, 3)])
            for s in samples[restart:] if round(s["boot_s"] + 40.0, 3) in truth]
    assert len(errs) >= 14 and max(errs) < 60.0, (t_boot0, errs)
    s = summarise(sim, rec, SPEEDUP)
    assert s["skipped_plans"] == 0 and s["plans"] >= 17
    print(f"issue 10 case 2: a real reboot at 40 s (70 s): tracker restarts "
          f"{d['tracker_restarts']}, track at restart {np.linalg.norm(track - truth[40.0]):.1f} m "
          f"from the target and {np.linalg.norm(track - cue):.0f} m from the t = 0 cue, max "
          f"error after {max(errs):.1f} m ({len(errs)} samples), skipped plans "
          f"{s['skipped_plans']}")


@pytest.mark.scenario
def test_link_delay_counts_in_the_plans_lateness():
    """Before: 1.5 s of delay on the way to the daemon read as 0.0 s late, 0 late plans."""
    rig = _fly(40.0, to_daemon=Faults(delay_s=1.5))
    d = rig.daemon_record()["summary"]
    lat = [p["latency_s"] for p in rig.daemon_record()["plans"]]
    assert len(lat) == 10 and all(1.45 <= x <= 1.75 for x in lat), lat
    assert d["deadline_misses"] == 10 and d["link_delay_s"] == pytest.approx(1.5, abs=0.1)
    clean = _fly(40.0).daemon_record()["summary"]
    assert clean["plan_latency_s_max"] < 0.3 and clean["deadline_misses"] == 0
    assert math.isclose(clean["link_delay_s"], 0.0, abs_tol=0.06)
    print(f"issue 10 case 7: 1.5 s delay to the daemon (40 s): latency {min(lat):.2f}-"
          f"{max(lat):.2f} s, late plans {d['deadline_misses']} of {len(lat)}, link delay "
          f"{d['link_delay_s']:.2f} s; no delay: max latency {clean['plan_latency_s_max']:.2f} "
          f"s, late {clean['deadline_misses']}")


@pytest.mark.unit
@pytest.mark.parametrize("behind_s", [1.1, 4.0, 9.5])
def test_a_burst_of_old_stamps_is_a_link_stall_not_a_reboot(behind_s):
    """Found by the soak (tests/test_soak.py): a relay that stalled 55 ms of wall time at 20x
    delivered a burst 1.1 s of vehicle time old, two stamps that confirmed each other, and the
    daemon declared a reboot (then crashed on its note). A burst up to 10 s old is a message
    overtaken on the link; a vehicle whose clock starts again from near zero rebooted."""
    vt = VehicleTime(stale_after_s=1.5)
    for k in range(600):                                  # 30 s at 20 Hz, 20x
        vt.stamp(0.05 * k, 1000.0 + 0.0025 * k)
    now = vt.clock.now_s
    for j in range(3):                                    # the stalled burst, in its order
        st = vt.stamp(now - behind_s + 0.05 * j, 1001.6)
        assert st is None or not st.reading.rebooted
    assert vt.clock.reboots == 0 and vt.clock.now_s == now
    st = vt.stamp(now + 0.05, 1001.61)                    # the link flows again
    assert st is not None and not st.reading.rebooted and vt.clock.now_s == now + 0.05
    for j in range(2):                                    # a real reboot: from 2 s again
        st = vt.stamp(2.0 + 0.05 * j, 1002.0 + 0.0025 * j)
    assert st is not None and st.reading.rebooted and vt.clock.reboots == 1
