"""guidance.plan_ledger: a plan's latency from its anchor stamp and the vehicle-to-wall rate,
against the closed form, and what waits for the rate."""

from __future__ import annotations

import pytest

from guidance.plan_ledger import PlanLedger

pytestmark = pytest.mark.unit


def test_latency_is_the_anchor_plus_the_wall_time_since_at_the_rate():
    led = PlanLedger(deadline_s=0.5)
    # planned for t = 100 s; the newest stamp (wall 50.0, vehicle 100.1); sent at wall 50.03
    led.add({"t_s": 100.0, "ms": 30.0}, (50.0, 100.1), 50.03)
    assert led.finish(rate=10.0, known=True) == []            # 100.1 + 0.03 * 10 - 100 = 0.4
    assert led.plans[0]["latency_s"] == pytest.approx(0.4) and led.plans[0]["missed"] is False
    led.add({"t_s": 104.0, "ms": 80.0}, (60.0, 104.0), 60.08)
    (late,) = led.finish(rate=10.0, known=True)               # 0.8 s > 0.5 s
    assert late["t_s"] == 104.0 and late["latency_s"] == pytest.approx(0.8)
    s = led.summary()
    assert (s["plans"], s["deadline_misses"], s["plan_deadline_s"]) == (2, 1, 0.5)
    assert s["plan_ms_median"] == pytest.approx(55.0) and s["plan_ms_max"] == 80.0
    assert s["plan_latency_s_median"] == pytest.approx(0.6)
    assert s["plan_latency_s_max"] == pytest.approx(0.8)


def test_a_plan_waits_for_a_known_rate_or_the_final_close():
    led = PlanLedger(deadline_s=0.5)
    led.add({"t_s": 0.0, "ms": 5.0}, (1.0, 0.0), 1.01)
    assert led.finish(rate=1.0, known=False) == [] and led.plans[0]["latency_s"] is None
    assert led.summary()["plan_latency_s_median"] is None and led.late == 0
    led.finish(rate=20.0, known=True)                         # the rate it was sent at
    assert led.plans[0]["latency_s"] == pytest.approx(0.2)
    led.add({"t_s": 4.0, "ms": 5.0}, (2.0, 4.0), 2.1)
    led.finish(rate=20.0, known=False, final=True)            # closed with the last rate
    assert led.plans[1]["latency_s"] == pytest.approx(2.0) and led.late == 1
    assert led.finish(rate=1.0, known=True) == []             # nothing left to work out
    assert led.plans[1]["latency_s"] == pytest.approx(2.0)
