"""The daemon's record of its plans, and how late each one was: no I/O, no clock.

A plan for instant ``t_s`` is late when its first setpoint reached the vehicle more than
``deadline_s`` of vehicle time after ``t_s``. The daemon knows when it sent it in wall time
only; the vehicle time it arrived at is the anchor's (a wall and a vehicle time,
``guidance.vehicle_time.VehicleTime.command_anchor``: from TIMESYNC, so the link's delay both
ways is in it) plus the wall time since, at the vehicle-to-wall rate
(``bridge.clock.VehicleRate``). The rate is not always known when the plan is made (the first
plan, the first after a pause): the plan then waits in ``unfinished`` until it is, or until
the record is closed (``finish(final=True)``, at the last rate seen). A plan added without an
anchor takes the one ``finish`` is given (the first plans come before the first TIMESYNC
answer: they wait for it)."""

from __future__ import annotations

import numpy as np


def plan_row(plan, uav, turn_factor: float, ms: float, wait_ms: float | None) -> dict:
    """The record of a plan (a ``guidance.controller.PlanStamp``) made from ``uav`` in ``ms``
    (the planner's own time); ``wait_ms``: from the newest telemetry stamp to its start."""
    return {"t_s": plan.t_s, "ms": ms, "wait_ms": wait_ms,
            "frames_per_step": plan.frames_per_step, "cost": float(plan.result.cost),
            "evals": int(plan.result.n_evals), "turn_factor": turn_factor,
            "uav": uav.tolist(), "controls": plan.controls.tolist()}


class PlanLedger:
    def __init__(self, deadline_s: float):
        self.deadline_s = deadline_s
        self.plans: list[dict] = []
        self._unfinished: list[tuple[int, tuple[float, float] | None, float]] = []

    def add(self, record: dict, anchor: tuple[float, float] | None, sent_wall_s: float) -> dict:
        """A plan (``record`` has its ``t_s``) whose first setpoint left at ``sent_wall_s``;
        ``anchor`` = (wall s, vehicle s): a command sent at that wall time reached the vehicle
        at that vehicle time (None: ``finish``'s). Its latency comes with the next ``finish``."""
        record = {**record, "latency_s": None, "missed": None}
        self.plans.append(record)
        self._unfinished.append((len(self.plans) - 1, anchor, sent_wall_s))
        return record

    def finish(self, rate: float, known: bool, final: bool = False,
               anchor: tuple[float, float] | None = None) -> list[dict]:
        """Work out the waiting latencies if the rate is ``known`` (or at ``final``, with
        ``rate`` as it is), plans without an anchor from ``anchor``; the plans found late."""
        if not self._unfinished or not (final or known):
            return []
        late = []
        for i, own, w_end in self._unfinished:
            if (own or anchor) is None:
                raise ValueError("a plan without an anchor needs finish(anchor=...)")
            (w_anchor, v_anchor), p = own or anchor, self.plans[i]
            p["latency_s"] = v_anchor + (w_end - w_anchor) * rate - p["t_s"]
            p["missed"] = p["latency_s"] > self.deadline_s
            if p["missed"]:
                late.append(p)
        self._unfinished.clear()
        return late

    @property
    def late(self) -> int:
        return sum(bool(p["missed"]) for p in self.plans)

    def summary(self) -> dict:
        ms = [p["ms"] for p in self.plans]
        lat = [p["latency_s"] for p in self.plans if p["latency_s"] is not None]
        return {
            "plans": len(self.plans),
            "plan_ms_median": float(np.median(ms)) if ms else None,
            "plan_ms_max": float(np.max(ms)) if ms else None,
            "plan_latency_s_median": float(np.median(lat)) if lat else None,
            "plan_latency_s_max": float(np.max(lat)) if lat else None,
            "deadline_misses": self.late,
            "plan_deadline_s": self.deadline_s,
        }
