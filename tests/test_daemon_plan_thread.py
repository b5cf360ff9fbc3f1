"""The daemon's planning thread: while a plan is made, the last plan's setpoints go on.

A scripted vehicle paced by the real clock at 20x, and a planner slowed by a sleep of
``SLOW_S`` real seconds (3 s of vehicle time): made on the loop itself, no setpoint leaves
while it sleeps (the stream waits, as an autopilot's offboard timeout would see it); on the
planning thread the last plan's setpoints go on all through it (the first plan has none
before it), one a tick, on the same plan instants."""

from __future__ import annotations

import time
from concurrent.futures import Future

import numpy as np
import pytest
from test_daemon_loop import FakeLink, ScriptedVehicle

from guidance.config import config_from_dict
from guidance.daemon import Daemon, DaemonSettings, PlanUnderWay
from sim_vehicle.vehicle import SimWorld

pytestmark = pytest.mark.scenario

SLOW_S = 0.15


class PacedClock:
    """Real seconds since the start; setting ``t`` (the vehicle's pace) waits until then."""

    def __init__(self):
        self._t0 = time.monotonic()
        self._target = 0.0

    def __call__(self) -> float:
        return time.monotonic() - self._t0

    @property
    def t(self) -> float:
        return self._target

    @t.setter
    def t(self, value: float) -> None:
        self._target = value
        ahead = value - self()
        if ahead > 0:
            time.sleep(ahead)


class SlowPlanner:
    """The real planner, after a sleep; the real-time spans of the sleeps are kept."""

    def __init__(self, inner, naps: list):
        self.inner, self.naps = inner, naps

    def plan(self, belief, warm_start=None):
        t0 = time.monotonic()
        time.sleep(SLOW_S)
        self.naps.append((t0, time.monotonic()))
        return self.inner.plan(belief, warm_start)


class StampedLink(FakeLink):
    def __init__(self):
        super().__init__()
        self.sent_at: list = []

    def send(self, msg) -> bool:
        if msg.get_type() == "SET_ATTITUDE_TARGET":
            self.sent_at.append(time.monotonic())
        return super().send(msg)


def _fly(in_thread: bool, seconds: float = 14.0):
    cfg = config_from_dict({"mode": "robust", "scenario": {"duration_s": 60.0}})
    link, wall = StampedLink(), PacedClock()
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(plan_in_thread=in_thread),
               wall_clock=wall)
    d.warm_up()
    naps: list = []
    planner_for = d.ctl.planner_for
    d.ctl.planner_for = lambda *a, **k: SlowPlanner(planner_for(*a, **k), naps)
    try:
        ScriptedVehicle(cfg, d, link, wall).fly(seconds)
        deadline = time.monotonic() + 5.0
        while d._in_flight is not None and time.monotonic() < deadline:   # the last plan
            d.step(wall())
    finally:
        d.close()
    sent = np.array(link.sent_at)
    during = [int(np.sum((sent > a) & (sent < b))) for a, b in naps]
    stamps = [m.time_boot_ms for m in link.of_type("SET_ATTITUDE_TARGET")]
    return d, during, stamps


def test_on_the_planning_thread_the_setpoints_go_on_while_a_plan_is_made():
    inline, during_inline, _ = _fly(False)
    thread, during_thread, stamps = _fly(True)
    assert [p["t_s"] for p in inline.plans] == [p["t_s"] for p in thread.plans] == \
        [0.0, 4.0, 8.0, 12.0]
    assert during_inline == [0, 0, 0, 0]                 # the stream waited for every plan
    # the first plan has no plan before it to stream; each later one 3 s of vehicle time at
    # 20x: tens of setpoints, at least a few under any load
    assert during_thread[0] == 0 and all(n >= 3 for n in during_thread[1:]), during_thread
    # one setpoint a tick: the grid's stamps never repeat and never go back
    assert stamps == sorted(stamps) and len(set(stamps)) == len(stamps)
    for d in (inline, thread):
        assert d.counters.commands_sent <= 10 * 14.0 + 5


def test_a_plan_begun_before_the_mission_restarted_is_dropped():
    cfg = config_from_dict({"mode": "robust", "scenario": {"duration_s": 60.0}})
    d = Daemon(FakeLink(), cfg, SimWorld(cfg, 0).prior(), DaemonSettings(plan_in_thread=True))
    d.ctl.start(0.0)
    job = d.ctl.prepare_plan(0.0, np.array([0.0, 0.0, 20.0, 0.0]))
    done: Future = Future()
    done.set_result(job.run())
    d._in_flight = PlanUnderWay(done, job, job.belief.uav, 1.0, 0.0, d._epoch - 1)   # before
    d._collect_plan()
    assert d._in_flight is None and d.ctl.plan is None and d.plans == []
    d._in_flight = PlanUnderWay(done, job, job.belief.uav, 1.0, 0.0, d._epoch)   # this one's
    d._collect_plan()
    assert d.ctl.plan is not None and d.ctl.plan.t_s == 0.0 and len(d.plans) == 1
    d.close()
