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

    def __init__(self, inner, naps: list, nap_s: float = SLOW_S):
        self.inner, self.naps, self.nap_s = inner, naps, nap_s

    def plan(self, belief, warm_start=None):
        t0 = time.monotonic()
        time.sleep(self.nap_s)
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


def _slowed(link, wall, in_thread: bool, duration_s: float, nap_s: float = SLOW_S):
    """A warmed-up daemon of robust's mission whose plans each sleep ``nap_s`` first; the
    config, and the naps' real-time spans."""
    cfg = config_from_dict({"mode": "robust", "scenario": {"duration_s": duration_s}})
    d = Daemon(link, cfg, SimWorld(cfg, 0).prior(), DaemonSettings(plan_in_thread=in_thread),
               wall_clock=wall)
    d.warm_up()
    naps: list = []
    planner_for = d.ctl.planner_for
    d.ctl.planner_for = lambda *a, **k: SlowPlanner(planner_for(*a, **k), naps, nap_s)
    return d, cfg, naps


def _fly(in_thread: bool, seconds: float = 14.0):
    link, wall = StampedLink(), PacedClock()
    d, cfg, naps = _slowed(link, wall, in_thread, 60.0)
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


def test_a_plan_begun_before_the_mission_restarted_is_dropped_one_before_a_loss_is_silent():
    cfg = config_from_dict({"mode": "robust", "scenario": {"duration_s": 60.0}})
    d = Daemon(FakeLink(), cfg, SimWorld(cfg, 0).prior(), DaemonSettings(plan_in_thread=True))
    sends: list = []
    d._send_command = sends.append
    d.ctl.start(0.0)
    job = d.ctl.prepare_plan(0.0, np.array([0.0, 0.0, 20.0, 0.0]))
    done: Future = Future()
    done.set_result((job.run(), 5.0))
    d._in_flight = PlanUnderWay(done, job, job.belief.uav, 1.0, None, d._epoch - 1)  # before
    d._collect_plan()
    assert d._in_flight is None and d.ctl.plan is None and d.plans == []
    d._in_flight = PlanUnderWay(done, job, job.belief.uav, 1.0, None, d._epoch)  # this one's
    d._collect_plan()
    assert d.ctl.plan is not None and d.ctl.plan.t_s == 0.0 and len(d.plans) == 1
    assert d.plans[0]["ms"] == 5.0                     # the planner's time, from the thread
    assert sends == [0.0]                               # its first setpoint, at its instant
    d._commands_from_s = 0.5                            # the position was lost after it began
    d._in_flight = PlanUnderWay(done, job, job.belief.uav, 1.0, None, d._epoch)
    d._collect_plan()
    assert len(d.plans) == 2 and sends == [0.0]         # kept (a warm start), not flown
    d.close()


class GappyLink(FakeLink):
    """A link that loses every message of the types in ``drop`` (all: ``ALL``)."""

    ALL = "all"

    def __init__(self):
        super().__init__()
        self.drop: set | str = set()

    def recv(self, deadline_s):
        while self.inbox:
            msg = self.inbox.popleft()
            if self.drop != self.ALL and msg.get_type() not in self.drop:
                return msg
        return None


def test_on_the_planning_thread_no_setpoint_comes_from_a_stale_plan():
    """Telemetry silent for 40 s, then the position alone lost for 20 s, with plans slow enough
    to be under way across them: a plan's first setpoint goes out when it is made; every
    later one comes from a plan at most two replanning periods before its tick (the one flown
    while its successor is made), never an older one (after the silence); none comes from a
    plan answering an instant before the position was lost."""
    from test_daemon_loop import Clock

    link, wall = GappyLink(), Clock()
    d, cfg, naps = _slowed(link, wall, True, 200.0, 0.02)   # fake wall ~80x: 20 ms ~ 2 s
    sent, installed = [], []
    send, install = d._send_command, d.ctl.install_plan

    def watched(tau):               # (tick, its plan's instant, first of that plan?, gate)
        sent.append((tau, d.ctl.plan.t_s, bool(installed), d._commands_from_s))
        installed.clear()
        send(tau)

    def installing(job, result):
        installed.append(job.t_s)
        return install(job, result)

    d._send_command, d.ctl.install_plan = watched, installing
    v = ScriptedVehicle(cfg, d, link, wall)
    try:
        v.fly(10.0)
        link.drop = GappyLink.ALL
        v.fly(40.0)
        link.drop = set()
        v.fly(10.0)
        link.drop = {"LOCAL_POSITION_NED", "GLOBAL_POSITION_INT"}
        v.fly(20.0)
        link.drop = set()
        v.fly(15.0)
    finally:
        d.close()
    r = d.ctl.replan_s
    assert d.counters.stale_events >= 1
    assert any(e["event"] == "position stale" for e in d.events)
    assert len(sent) >= 20 and len(naps) >= 3     # it flew and planned (how much: the load)
    for tau, plan_t, first, commands_from in sent:
        assert tau >= plan_t - 1e-9 and plan_t > commands_from, (tau, plan_t, commands_from)
        if not first:               # a plan's first setpoint goes when it is made, however late
            assert tau < plan_t + 2 * r, (tau, plan_t)
