"""The daemon's vehicle time: the autopilot's stamps in, one timeline out. Pure (the wall time
is given by the caller).

``VehicleTime.stamp(boot_s, wall_s)`` takes every stamp of the vehicle's autopilot (the one
clock source: the daemon drops other components' telemetry before it gets here) through the
``bridge.clock.VehicleClock`` and its plausibility gate, and keeps with it what the daemon
plans and commands on:

- ``boot_zero_s``: the timeline time of boot time 0 (``timeline(boot_s)`` places a stamp);
- ``rate``: vehicle seconds per wall second, recent (``bridge.clock.VehicleRate``), and
  ``now(wall_s)``, vehicle time now, from the newest stamp and the wall time since;
- ``silence``: telemetry silent for ``stale_after_s`` of wall time (``bridge.clock.Silence``);
- ``away_s`` of a reboot: the vehicle time that passed unseen between the last stamp of the
  old boot and the first of the new (the wall time between them at the old rate), over which
  the tracker's belief is carried (the timeline itself carries on from its last stamp);
- ``command_anchor``: a (wall s, vehicle s) pair such that a command sent at wall time ``w``
  reaches the vehicle at vehicle time ``v + (w - w_anchor) rate``, link delay included. From
  TIMESYNC (``synced``): a request sent at wall ``ts1`` reached the vehicle at its time
  ``tc1``, so a command sent at ``w`` arrives at ``tc1 + (w - ts1) rate`` over the same link,
  whatever the split of the round trip between the two ways; the answer with the shortest
  round trip of the last ``SYNC_KEPT`` is used (the least queued). ``anchored`` once there is
  one, or none came for ``MAX_ROUND_TRIP_S`` since the first stamp (or a pause, a reboot):
  the newest stamp and the wall time since, then, and the link delay is not seen.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from bridge.clock import ClockReading, Silence, VehicleClock, VehicleRate

MAX_AHEAD_S = 2.0            # a stamp further ahead of the newest waits for a second one
# a stamp up to this far behind the newest is a message overtaken on the link, not a reboot:
# at 20x a link that stalls for half a second of wall time delivers a burst 10 s old (the
# soak, tests/test_soak.py, saw a 55 ms stall read as a reboot at 1 s), and no autopilot is
# back on the air within 10 s of vehicle time of a reboot
REBOOT_BACK_S = 10.0
MAX_ROUND_TRIP_S = 5.0       # wall s: a TIMESYNC answer later than this is not ours or useless
SYNC_KEPT = 8                # TIMESYNC answers the anchor is chosen from


@dataclass(frozen=True)
class Stamped:
    """A stamp on the timeline: the clock's reading, the telemetry silence it ends (wall s,
    None if none), the vehicle time unseen before it (s; only a reboot's matters), whether it
    is the first."""

    reading: ClockReading
    silence_ended_s: float | None
    away_s: float
    first: bool


class VehicleTime:
    def __init__(self, stale_after_s: float):
        self.clock = VehicleClock(reboot_jump_s=REBOOT_BACK_S, max_ahead_s=MAX_AHEAD_S)
        self.rate = VehicleRate()
        self.silence = Silence(stale_after_s)
        self.boot_zero_s = 0.0
        self._syncs: deque = deque(maxlen=SYNC_KEPT)      # (round trip s, ts1 wall, tc1 vehicle)
        self._unsynced_since: float | None = None         # wall s

    @property
    def now_s(self) -> float | None:
        """The newest vehicle time (None before the first stamp)."""
        return self.clock.now_s

    def timeline(self, boot_s: float) -> float:
        return boot_s + self.boot_zero_s

    def now(self, wall_s: float) -> float:
        """Vehicle time at ``wall_s``: the newest stamp plus the wall time since, at the rate."""
        v = self.rate.now(wall_s)
        return v if v is not None else (self.clock.now_s or 0.0)

    def stamp(self, boot_s: float, wall_s: float) -> Stamped | None:
        """A stamp of the vehicle's clock that came at ``wall_s``; None if the gate holds it.
        ``bridge.fields.FieldError`` for a stamp that is no time since boot."""
        before = self.clock.now_s
        reading = self.clock.update(boot_s)
        if reading.held:
            return None
        away_s = 0.0 if before is None else max(self.now(wall_s) - before, 0.0)
        gap = self.silence.heard(wall_s)
        if gap is not None:
            self.rate.clear()                          # the pause is not a rate
            self._syncs.clear()
        if reading.rebooted or before is None:
            self.boot_zero_s = reading.t_s - reading.boot_s
        if reading.rebooted or before is None or gap is not None:
            self._unsynced_since = wall_s
        if reading.rebooted:
            self.rate.clear()
            self._syncs.clear()
        if before is None or self.clock.now_s > before:
            self.rate.add(wall_s, self.clock.now_s)
        return Stamped(reading, gap, away_s, before is None)

    def synced(self, tc1_boot_s: float, ts1_wall_s: float, wall_s: float) -> bool:
        """A TIMESYNC answer: our request of wall ``ts1_wall_s`` reached the vehicle at its boot
        time ``tc1_boot_s``; it came back at ``wall_s``. False if it cannot be ours (no
        round trip, or a longer one than ``MAX_ROUND_TRIP_S``) or its time is not the
        vehicle clock's (more than the round trip and ``MAX_AHEAD_S`` from it)."""
        rtt = wall_s - ts1_wall_s
        if self.clock.now_s is None or not 0.0 <= rtt <= MAX_ROUND_TRIP_S:
            return False
        v = self.timeline(tc1_boot_s)
        ahead = v - self.now(ts1_wall_s)           # the round trip's share, in vehicle s
        if not -MAX_AHEAD_S <= ahead <= rtt * self.rate.rate + MAX_AHEAD_S:
            return False
        self._syncs.append((rtt, ts1_wall_s, v))
        return True

    def latency_basis(self, wall_s: float) -> dict:
        """``PlanLedger.finish``'s rate, whether it is known (and the anchor: ``anchored``),
        and the anchor."""
        return {"rate": self.rate.rate, "known": self.rate.known and self.anchored(wall_s),
                "anchor": self.command_anchor(wall_s)}

    def anchored(self, wall_s: float) -> bool:
        """A TIMESYNC answer is in, or none is coming (``command_anchor`` falls back)."""
        return bool(self._syncs) or (self._unsynced_since is not None
                                     and wall_s - self._unsynced_since > MAX_ROUND_TRIP_S)

    @property
    def link_delay_s(self) -> float | None:
        """The shortest recent TIMESYNC round trip in vehicle seconds; None without one."""
        return min(self._syncs)[0] * self.rate.rate if self._syncs else None

    def command_anchor(self, wall_s: float) -> tuple[float, float]:
        """(wall s, vehicle s): a command sent at wall ``w`` reaches the vehicle at vehicle
        time ``v + (w - w_anchor) rate``; without TIMESYNC the newest stamp's (no link delay)."""
        if self._syncs:
            _, w, v = min(self._syncs)
            return w, v
        return self.rate.last or (wall_s, self.clock.now_s or 0.0)
