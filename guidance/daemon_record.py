"""The daemon's record: its summary (counters, clock, frames, link, plans), the JSON record
``--record PATH`` writes (summary, samples, plans, events, flight), its status line and the
vehicle's first heartbeat described. Reads a ``guidance.daemon.Daemon``, changes nothing."""

from __future__ import annotations

import logging
import math
from dataclasses import asdict

import numpy as np

CLOCK_COUNTERS = ("reboots", "reordered", "held", "jumps", "rejected")


def summary(d) -> dict:
    """The record's summary of daemon ``d`` (its latencies finished by the caller)."""
    signing = d.link.signing_counters()
    return {
        **d.ledger.summary(),
        "energy_reported_wh": d.vehicle.energy_wh,
        "tracker_restarts": d.ctl.restarts,
        "tracker": asdict(d.ctl.tracker.stats) if d.ctl.tracker else None,
        "clock": {k: getattr(d.clock, k) for k in CLOCK_COUNTERS},
        "assembler": d.frames.assembler.snapshot(),
        "frames_dropped": dict(d.frames.dropped),
        "link_delay_s": d.time.link_delay_s,
        "link": d.link.counters.snapshot(),
        "signing": None if signing is None else asdict(signing),
        "handover": d.handover.snapshot(),
        "operator": dict(d.desk.counts),
        "position_source": d.vehicle.source,
        "turn_fit": d.turn.snapshot(),
        "freshness": {**d.vehicle.freshness.snapshot(), "old_frames": d.vehicle.old_frames},
        **asdict(d.counters),
    }


def first_heartbeat(hb, profile) -> list[tuple[int, str]]:
    """(log level, line) of the vehicle's first heartbeat: what it is, and a warning if its
    autopilot is not the profile's."""
    lines = [(logging.INFO, f"vehicle: type {hb.mav_type}, autopilot {hb.autopilot}, custom "
                            f"mode {hb.custom_mode}, {'armed' if hb.armed else 'disarmed'}")]
    if hb.autopilot != profile.autopilot:
        lines.append((logging.WARNING, f"the vehicle's autopilot id is {hb.autopilot}, the "
                                       f"{profile.name} profile expects {profile.autopilot}"))
    return lines


def status_line(d, now: float) -> str:
    """The log's periodic line: the handover state, plans (late), commands, frames, and each
    track's position sd at ``now``."""
    _, covs = d.ctl.estimate(now)
    sd = ", ".join(f"{math.sqrt(np.trace(c[:2, :2])):.0f}" for c in covs)
    desk = d.desk.status()
    return (f"t={now:.0f} s: {d.handover.state}, {len(d.plans)} plans ({d.ledger.late} late), "
            f"{d.counters.commands_sent} commands, {d.counters.frames} frames, track sd {sd} m"
            + (f", {desk}" if desk else ""))


def record(d) -> dict:
    """What ``--record PATH`` writes."""
    return {"summary": d.summary(), "samples": d.samples, "plans": d.ledger.plans,
            "events": d.events, "flight": d.flight}
