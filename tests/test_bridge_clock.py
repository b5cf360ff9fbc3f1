"""bridge.clock: vehicle seconds from boot stamps, reboots, reordering and wraps."""

from __future__ import annotations

import pytest

from bridge.clock import WRAP_S, Silence, VehicleClock, VehicleRate
from bridge.fields import FieldError

pytestmark = pytest.mark.unit


def test_boot_time_is_vehicle_time_until_a_reboot():
    c = VehicleClock()
    assert not c.started
    for ms in (1000, 1050, 1100):
        r = c.update_boot_ms(ms)
        assert r.t_s == ms / 1000 and not r.rebooted
    assert c.update_usec(1_150_000).t_s == pytest.approx(1.15)
    assert c.now_s == pytest.approx(1.15) and c.reboots == 0


def test_backward_jump_is_a_reboot_and_time_carries_on():
    c = VehicleClock(reboot_jump_s=1.0)
    c.update_boot_ms(400_000)
    r = c.update_boot_ms(2_000)                     # vehicle came back 2 s into a new boot
    assert r.rebooted and c.reboots == 1 and r.boot_s == 2.0
    assert r.t_s == 400.0                           # never backwards
    r2 = c.update_boot_ms(3_000)
    assert not r2.rebooted and r2.t_s == pytest.approx(401.0)
    assert c.now_s == pytest.approx(401.0)


def test_small_backward_step_is_reordering_not_reboot():
    c = VehicleClock(reboot_jump_s=1.0)
    c.update_boot_ms(10_000)
    r = c.update_usec(9_700_000)                    # a camera frame stamped 0.3 s earlier
    assert not r.rebooted and r.t_s == pytest.approx(9.7)
    assert c.now_s == 10.0 and c.reordered == 1 and c.reboots == 0


def test_time_boot_ms_wrap_is_not_a_reboot():
    c = VehicleClock()
    c.update_boot_ms(2**32 - 2_000)                 # 2 s before the uint32 wrap
    r = c.update_boot_ms(1_000)
    assert not r.rebooted and r.t_s == pytest.approx(WRAP_S + 1.0)


def test_unix_time_and_garbage_refused():
    c = VehicleClock()
    with pytest.raises(FieldError):
        c.update_usec(1_700_000_000_000_000)        # UNIX microseconds, not boot time
    with pytest.raises(FieldError):
        c.update(float("nan"))
    with pytest.raises(ValueError):
        VehicleClock(reboot_jump_s=0.0)


# ---- VehicleRate --------------------------------------------------------------------------
def test_vehicle_rate_from_the_recent_window():
    r = VehicleRate(window_s=2.0, min_span_s=0.5)
    assert r.now(5.0) is None and not r.known and r.rate == 1.0
    for i in range(11):                       # 10x: 0.1 wall s -> 1 vehicle s
        r.add(100.0 + 0.1 * i, 20.0 + i)
    assert r.known and r.rate == pytest.approx(10.0)
    assert r.now(101.5) == pytest.approx(30.0 + 0.5 * 10.0)
    for i in range(1, 31):                    # then 2x for 3 s: the window forgets the 10x
        r.add(101.0 + 0.1 * i, 30.0 + 0.2 * i)
    assert r.rate == pytest.approx(2.0)
    r.clear()
    assert r.last is None and not r.known and r.now(200.0) is None
    r.add(200.0, 50.0)
    r.add(200.01, 50.1)                       # too short a span: the old rate stays
    assert r.rate == pytest.approx(2.0) and not r.known


def test_silence_goes_once_after_its_time_and_reports_the_gap_it_ends():
    s = Silence(1.5)
    assert not s.fresh and not s.went_silent(100.0)          # nothing heard: nothing to lose
    assert s.heard(0.0) is None and s.fresh                   # the first stamp ends no gap
    assert not s.went_silent(1.5)                             # 1.5 s is not yet silence
    assert s.went_silent(1.51) and not s.fresh
    assert not s.went_silent(5.0)                             # said once
    assert s.heard(4.0) == pytest.approx(4.0)                 # silent since the last stamp
    assert s.heard(4.1) is None and s.fresh
    assert not s.went_silent(5.6) and s.went_silent(5.7)
