"""``VehicleClock``: the daemon's time, from the vehicle's time_boot_ms / time_usec stamps.

The daemon runs on vehicle time, never on its own wall clock (the sim may run faster than real
time). Feed every stamp received to ``update_boot_ms`` / ``update_usec``; each returns a
``ClockReading`` with ``t_s``, the stamp on one monotonic timeline, and ``rebooted``.

- Within one boot ``t_s`` is the boot time plus a constant (0 until the first reboot), so it
  matches the vehicle's own clock and logs.
- A stamp more than ``reboot_jump_s`` behind the newest one means the vehicle rebooted: the
  reading says ``rebooted=True`` (the tracker restarts), ``reboots`` counts it, and the
  timeline carries on from where it was, so ``now_s`` never goes back.
- A stamp a little behind the newest (less than ``reboot_jump_s``) is a message overtaken by
  another stream (a camera frame stamped at capture, sent after later telemetry): it maps to
  its own ``t_s`` and leaves ``now_s`` alone; ``reordered`` counts it.
- time_boot_ms wraps after 2^32 ms (49.7 days): a jump from the last 10 s before the wrap to
  the first 10 s after it is a wrap, not a reboot.

With ``max_ahead_s`` set (the daemon's clock) every stamp passes a plausibility gate, so one
wrong stamp cannot move the timeline: a stamp more than ``max_ahead_s`` ahead of the newest, or
more than ``reboot_jump_s`` behind it, is *held* (``ClockReading.held``: not adopted; its
message is not placed on the timeline) until a second stamp confirms it: one at most
``CONFIRM_S`` after it, with the old clock silent meanwhile (advanced by no more than
``CONFIRM_S``). A vehicle that rebooted, or comes back after a blackout, gives that at once (its
next stamp, tens of ms later, and the old clock has stopped); a rogue stamp does not (the
vehicle's own clock runs on). A confirmed jump ahead is adopted (``jumps``), a confirmed jump
back is a reboot; an unconfirmed one is dropped and counted (``rejected``). A held stamp a
second held stamp does not confirm takes its place.

Known limit: a message from before a reboot that arrives after it looks like a forward jump.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

from bridge.fields import MAX_BOOT_S, FieldError

WRAP_S = 2**32 / 1000.0       # time_boot_ms period
WRAP_WINDOW_S = 10.0
CONFIRM_S = 0.5               # a held jump is confirmed by a stamp this close after it


@dataclass(frozen=True)
class ClockReading:
    t_s: float          # the stamp on the daemon's monotonic vehicle timeline
    boot_s: float       # the stamp as sent: seconds since the vehicle booted
    rebooted: bool      # this stamp showed that the vehicle rebooted
    held: bool = False  # a jump not confirmed yet: not adopted, ``t_s`` is the newest time


class VehicleClock:
    def __init__(self, reboot_jump_s: float = 1.0, max_ahead_s: float | None = None):
        if not reboot_jump_s > 0:
            raise ValueError(f"reboot_jump_s must be > 0, got {reboot_jump_s}")
        if max_ahead_s is not None and not max_ahead_s > 0:
            raise ValueError(f"max_ahead_s must be > 0, got {max_ahead_s}")
        self.reboot_jump_s = reboot_jump_s
        self.max_ahead_s = max_ahead_s
        self._held: tuple[float, float] | None = None   # (held boot_s, _last_boot_s then)
        self.held = 0                 # stamps held (jumps not adopted when they came)
        self.jumps = 0                # confirmed jumps ahead, adopted
        self.rejected = 0             # held jumps never confirmed
        self._offset_s = 0.0          # t_s = boot_s + offset within the current boot
        self._last_boot_s: float | None = None
        self.now_s: float | None = None   # newest t_s seen (None before the first stamp)
        self.reboots = 0
        self.reordered = 0

    @property
    def started(self) -> bool:
        return self.now_s is not None

    def update_boot_ms(self, time_boot_ms: int) -> ClockReading:
        return self.update(time_boot_ms * 1e-3)          # ms -> s

    def update_usec(self, time_usec: int) -> ClockReading:
        """time_usec of a boot-clock stamp; UNIX-time stamps (too large) raise FieldError."""
        boot_s = time_usec * 1e-6                         # us -> s
        if boot_s > MAX_BOOT_S:
            raise FieldError("clock", "time_usec", time_usec, "not a time since boot")
        return self.update(boot_s)

    def update(self, boot_s: float) -> ClockReading:
        if not 0.0 <= boot_s <= MAX_BOOT_S:
            raise FieldError("clock", "boot_s", boot_s, f"outside [0, {MAX_BOOT_S:g}] s")
        if self._last_boot_s is None:
            self._last_boot_s = boot_s
            self.now_s = boot_s
            return ClockReading(boot_s, boot_s, False)
        if self.max_ahead_s is not None and not self._plausible(boot_s):
            return ClockReading(self.now_s, boot_s, False, held=True)
        rebooted = False
        back_s = self._last_boot_s - boot_s
        if back_s > self.reboot_jump_s:
            if self._last_boot_s > WRAP_S - WRAP_WINDOW_S and boot_s < WRAP_WINDOW_S:
                self._offset_s += WRAP_S                  # time_boot_ms wrapped
            else:
                rebooted = True
                self.reboots += 1
                self._offset_s = self.now_s - boot_s      # carry on from where we were
            self._last_boot_s = boot_s
        elif back_s > 0.0:
            self.reordered += 1
        else:
            self._last_boot_s = boot_s
        t_s = boot_s + self._offset_s
        if t_s > self.now_s:
            self.now_s = t_s
        return ClockReading(t_s, boot_s, rebooted)

    def _plausible(self, boot_s: float) -> bool:
        """The gate: False holds the stamp. A stamp within the window of the newest passes
        (and drops a held one the old clock has outrun); one outside it passes only when it
        confirms the held one (the wrap passes as it is)."""
        last = self._last_boot_s
        if -self.reboot_jump_s <= boot_s - last <= self.max_ahead_s or (
                last > WRAP_S - WRAP_WINDOW_S and boot_s < WRAP_WINDOW_S):
            if self._held is not None and last - self._held[1] > CONFIRM_S:
                self._held = None                  # the old clock ran on: a rogue stamp
                self.rejected += 1
            return True
        held = self._held
        if held is not None and 0.0 <= boot_s - held[0] <= CONFIRM_S \
                and last - held[1] <= CONFIRM_S:
            self._held = None
            if boot_s > last:
                self.jumps += 1
            return True
        if held is not None:
            self.rejected += 1                     # replaced by this one
        self._held = (boot_s, last)
        self.held += 1
        return False


class VehicleRate:
    """Vehicle seconds per wall second, from the (wall, vehicle) time pairs of the last
    ``window_s`` of wall time: pure, fed by the caller (``add`` when vehicle time advanced).

    ``now(wall_s)`` is the newest vehicle time plus the wall time since, at the rate (the
    last one worked out, 1.0 before any); ``known`` once the pairs span ``min_span_s`` (and
    three of them), so a latency is not measured from a rate of one pair. ``clear`` after a
    pause or a reboot: a pause is not a rate.
    """

    def __init__(self, window_s: float = 2.0, min_span_s: float = 0.5):
        self.window_s = window_s
        self.min_span_s = min_span_s
        self._pairs: deque = deque()           # (wall_s, vehicle_s)
        self.rate = 1.0

    def add(self, wall_s: float, vehicle_s: float) -> None:
        p = self._pairs
        p.append((wall_s, vehicle_s))
        while len(p) > 2 and wall_s - p[0][0] > self.window_s:
            p.popleft()
        (w0, v0), (w1, v1) = p[0], p[-1]
        if w1 - w0 > 0.05:
            self.rate = (v1 - v0) / (w1 - w0)   # d vehicle / d wall over the window

    def clear(self) -> None:
        self._pairs.clear()

    @property
    def last(self) -> tuple[float, float] | None:
        return self._pairs[-1] if self._pairs else None

    @property
    def known(self) -> bool:
        p = self._pairs
        return len(p) >= 3 and p[-1][0] - p[0][0] >= self.min_span_s

    def now(self, wall_s: float) -> float | None:
        """Vehicle time at ``wall_s``; None before any pair."""
        if not self._pairs:
            return None
        w, v = self._pairs[-1]
        return v + (wall_s - w) * self.rate


class Silence:
    """Whether telemetry flows, by the wall clock: silent once nothing came for ``after_s``
    (a frozen or unplugged vehicle, whose own clock stops with it). Pure, fed by the caller."""

    def __init__(self, after_s: float):
        self.after_s = after_s
        self.fresh = False                     # nothing heard yet counts as not flowing
        self._last_wall: float | None = None
        self._silent_since: float | None = None

    def heard(self, wall_s: float) -> float | None:
        """A stamp came at ``wall_s``: the length of the silence it ends, if it ends one."""
        self._last_wall = wall_s
        if self.fresh:
            return None
        self.fresh = True
        gap = None if self._silent_since is None else wall_s - self._silent_since
        self._silent_since = None
        return gap

    def went_silent(self, wall_s: float) -> bool:
        """True once, at the first check after ``after_s`` without a stamp."""
        if self.fresh and self._last_wall is not None and wall_s - self._last_wall > self.after_s:
            self.fresh = False
            self._silent_since = self._last_wall
            return True
        return False
