"""The command schedule against brute force: the ticks it picks are the ones an enumeration of
the plan's grid picks, for services at random times; and its rules one by one."""

from __future__ import annotations

import math

import numpy as np
import pytest

from guidance.command_schedule import CommandSchedule

pytestmark = pytest.mark.unit

PERIOD = 0.1
STEP = 4.0          # plan instants every 4 s


def brute_latest_tick(t_plan: float, last_sent: float, now: float, next_plan: float):
    """Enumerate the plan's grid: the latest tick after the last one sent and at or before
    now, unless it is the next plan's (at or after its instant: the next plan goes first)."""
    ticks = [t_plan + k * PERIOD for k in range(int(2 * STEP / PERIOD))]
    ok = [t for t in ticks if last_sent + 1e-6 < t <= now + 1e-6]
    return max(ok) if ok and max(ok) < next_plan - 1e-6 else None


def test_ticks_match_an_enumeration_of_the_grid_for_random_service_times():
    rng = np.random.default_rng(7)
    for trial in range(200):
        s = CommandSchedule(PERIOD)
        t_plan = float(rng.uniform(0, 100))
        ready = t_plan + float(rng.uniform(0, 0.35))        # the plan comes this much later
        s.start(t_plan)
        first = s.after_plan(t_plan, ready)
        assert first == pytest.approx(max(t_plan, ready))
        sent = [first]
        now = ready
        next_plan = t_plan + STEP
        while now < next_plan + 0.5:
            now += float(rng.exponential(0.08))             # services at random times
            want = brute_latest_tick(t_plan, sent[-1], now, next_plan)
            got = s.tick_due(now, next_plan)
            if want is None:
                assert got is None, (trial, now, sent[-1])
                continue
            assert got == pytest.approx(want, abs=1e-9), (trial, now)
            s.ticked(got)
            sent.append(got)
        assert all(b > a for a, b in zip(sent, sent[1:], strict=False))
        assert max(sent) < next_plan


def test_a_late_service_sends_the_newest_tick_once_not_a_burst():
    s = CommandSchedule(PERIOD)
    s.start(0.0)
    s.after_plan(0.0, 0.0)
    assert s.tick_due(0.05, 4.0) is None                    # the next tick is 0.1
    tau = s.tick_due(1.234, 4.0)
    assert tau == pytest.approx(1.2)
    s.ticked(tau)
    assert s.tick_due(1.25, 4.0) is None                    # 1.3 is not yet due
    assert s.tick_due(1.3, 4.0) == pytest.approx(1.3)


def test_ticks_at_the_next_plan_wait_for_it():
    s = CommandSchedule(PERIOD)
    s.start(0.0)
    s.after_plan(0.0, 0.0)
    assert s.tick_due(4.0, 4.0) is None
    assert s.tick_due(5.0, 4.0) is None
    assert s.tick_due(3.95, 4.0) == pytest.approx(3.9)


def test_a_late_plan_goes_out_at_once_and_the_grid_resumes_on_its_instant():
    s = CommandSchedule(PERIOD)
    s.start(0.0)
    assert s.after_plan(8.0, 8.234) == pytest.approx(8.234)
    assert s.next_s == pytest.approx(8.3)
    assert s.after_plan(12.0, 11.9) == pytest.approx(12.0)  # ready early: stamped its instant
    assert s.next_s == pytest.approx(12.1)


def test_a_plan_made_while_the_last_ones_stream_went_on_takes_the_next_tick():
    """On the daemon's planning thread the last plan streams past the new plan's instant (4.0);
    the new plan's first setpoint at 4.234 stands for the tick 4.3: one setpoint a tick."""
    s = CommandSchedule(PERIOD)
    s.start(0.0)
    s.sent(s.after_plan(0.0, 0.0), 0.0)
    sent, now = [0.0], 0.0
    while now < 4.234 - 1e-9:                  # the next plan's instant moved on to 8.0
        now = min(now + 0.05, 4.234)
        if (tau := s.tick_due(now, 8.0)) is not None:
            s.ticked(tau)
            s.sent(tau, 0.0)
            sent.append(tau)
    assert sent[-1] == pytest.approx(4.2)
    assert s.after_plan(4.0, 4.234) == pytest.approx(4.234)
    assert s.next_s == pytest.approx(4.4)
    sent.append(4.234)
    slots = np.floor(np.array(sent) / PERIOD + 1e-6)      # the tick each setpoint stands for
    slots[-1] += 1                                         # 4.234 for 4.3
    assert len(set(slots)) == len(slots) == 44
    # ready in a slot whose tick has not gone out yet (4.3): it stands for that one
    s.sent(4.234, 0.0)
    s.ticked(4.4)
    s.sent(4.4, 0.0)
    assert s.after_plan(4.4, 4.4 + 0.15) == pytest.approx(4.55)   # the slot of 4.5, not sent
    assert s.next_s == pytest.approx(4.6)


def test_bank_slew_limits_the_change_per_second_and_only_when_asked():
    free = CommandSchedule(PERIOD)
    free.sent(0.0, math.radians(-30))
    assert free.bank(0.1, math.radians(30)) == pytest.approx(math.radians(30))
    s = CommandSchedule(PERIOD, bank_slew_deg_s=45.0)
    assert s.bank(0.0, math.radians(30)) == pytest.approx(math.radians(30))   # nothing sent
    s.sent(0.0, math.radians(-30))
    assert math.degrees(s.bank(0.1, math.radians(30))) == pytest.approx(-25.5)
    assert math.degrees(s.bank(0.1, math.radians(-40))) == pytest.approx(-34.5)
    assert math.degrees(s.bank(0.1, math.radians(-28))) == pytest.approx(-28.0)
    assert math.degrees(s.bank(1.0, math.radians(30))) == pytest.approx(15.0)
    assert s.bank(0.0, math.radians(30)) == pytest.approx(math.radians(-30))  # no time, no move


def test_loop_dt_is_the_time_since_the_last_setpoint_within_bounds():
    s = CommandSchedule(PERIOD)
    assert s.loop_dt(5.0) == PERIOD
    s.sent(5.0, 0.0)
    assert s.loop_dt(5.1) == pytest.approx(0.1)
    assert s.loop_dt(5.0) == pytest.approx(1e-3)
    assert s.loop_dt(60.0) == 1.0


def test_speed_goes_on_the_first_setpoint_on_a_change_and_every_refresh():
    s = CommandSchedule(PERIOD, refresh_s=10.0)
    sent = [t for t, v in [(0.0, 20.0), (0.1, 20.0), (5.0, 20.0), (5.1, 21.5), (5.2, 21.5),
                           (15.0, 21.5), (15.1, 21.5)] if s.speed_due(t, v)]
    assert sent == [0.0, 5.1, 15.1]


def test_height_every_refresh_and_both_again_after_forget():
    s = CommandSchedule(PERIOD, refresh_s=10.0)
    assert [t for t in (0.0, 3.0, 9.9, 10.0, 12.0) if s.height_due(t)] == [0.0, 10.0]
    assert s.speed_due(12.0, 20.0)
    assert not s.speed_due(12.1, 20.0) and not s.height_due(12.1)
    s.forget()                                               # the mode was re-entered
    assert s.speed_due(12.2, 20.0) and s.height_due(12.2)


@pytest.mark.parametrize("kw", [{"period_s": 0.0}, {"period_s": 0.1, "refresh_s": 0.0},
                                {"period_s": 0.1, "bank_slew_deg_s": -1.0}])
def test_bad_settings_are_refused(kw):
    with pytest.raises(ValueError, match="must be"):
        CommandSchedule(**kw)
