"""The freshness rule: every input the daemon plans from has an age limit in vehicle time.

An input is fresh at vehicle time ``t`` while its newest sample is at most its limit old
(``t - t_sample <= max_age_s``). An older one is not used: another source takes over where
one exists, and without a fresh position the daemon stops commanding, as it does when
telemetry stops (``guidance.vehicle_state`` and ``guidance.daemon`` apply the rule; this module
keeps the ages and says when they change). The limits (``MaxAges``, config keys
``daemon.position_max_age_s`` and the others, vehicle seconds):

- position, 1.0 s: LOCAL_POSITION_NED, else GLOBAL_POSITION_INT about the vehicle's origin; ten
  samples at the SPEC's 10 Hz, and the longest the planner predicts a sample to its instant;
- attitude, 1.0 s: ATTITUDE (20 Hz); no substitute: its roll is not used (the daemon's own
  speed and height loop, PX4's, takes the commanded bank instead);
- airspeed, 1.0 s: VFR_HUD (4 Hz); the ground speed of the position takes over;
- camera, 6.0 s: three frames at the default 2 s; no substitute: the tracks are predicted, and
  a frame that arrives older than this is not used.

``Freshness.check(now_s)`` gives each change once, as a ``Change`` (an input gone stale, one
fresh again), and ``went_stale`` counts them. An input never heard is not stale: it may not have
started. Vehicle time that moves by more than the position limit between two checks (every
stream was silent: a blackout, or the first stamps after one) gives every input its limit again
from there: that silence was all of them, not one input going stale. Pure: no clock, no I/O.
"""

from __future__ import annotations

from dataclasses import dataclass

POSITION_SOURCES = ("local_position", "global_position")
INPUTS = (*POSITION_SOURCES, "attitude", "airspeed", "camera")


@dataclass(frozen=True)
class MaxAges:
    """The age limits in vehicle seconds (the ``daemon`` config section's ``*_max_age_s``)."""

    position_s: float = 1.0     # either position source
    attitude_s: float = 1.0
    airspeed_s: float = 1.0
    camera_s: float = 6.0       # a camera's pose and frames (it may be slower than telemetry)

    @classmethod
    def from_config(cls, daemon_cfg) -> MaxAges:
        d = daemon_cfg
        return cls(d.position_max_age_s, d.attitude_max_age_s, d.airspeed_max_age_s,
                   d.camera_max_age_s)

    def of(self, name: str) -> float:
        """The limit of input ``name`` (one of ``INPUTS``)."""
        return self.position_s if name in POSITION_SOURCES else getattr(self, f"{name}_s")


@dataclass(frozen=True)
class Change:
    name: str            # one of INPUTS
    stale: bool          # True: it went stale; False: it is fresh again
    age_s: float         # its newest sample's age at the check


class Freshness:
    """The newest sample time of each input and whether it is stale, as last checked."""

    def __init__(self, max_ages: MaxAges | None = None):
        self.max_ages = max_ages or MaxAges()
        self.went_stale = dict.fromkeys((*INPUTS, "position"), 0)   # "position": all of them
        self.clear()

    def clear(self) -> None:
        """A reboot: nothing heard yet (the counts stay)."""
        self._last_s: dict[str, float | None] = dict.fromkeys(INPUTS)
        self._stale = dict.fromkeys(INPUTS, False)
        self._checked_s: float | None = None
        self._resumed_s: float | None = None

    def heard(self, name: str, t_s: float) -> None:
        last = self._last_s[name]
        self._last_s[name] = t_s if last is None else max(last, t_s)

    def last_s(self, name: str) -> float | None:
        return self._last_s[name]

    def fresh(self, name: str, t_s: float) -> bool:
        """Heard, and not older than its limit at ``t_s`` (its limit counted again from a
        silence of every stream)."""
        last = self._last_s[name]
        if last is None:
            return False
        since = last if self._resumed_s is None else max(last, self._resumed_s)
        return t_s - since <= self.max_ages.of(name) + 1e-9

    def check(self, now_s: float) -> list[Change]:
        """The inputs that went stale or came back since the last check, at vehicle time
        ``now_s``."""
        if self._checked_s is not None and now_s - self._checked_s > self.max_ages.position_s:
            self._resumed_s = now_s                        # every stream was silent
        self._checked_s = now_s if self._checked_s is None else max(self._checked_s, now_s)
        changes = []
        for name in INPUTS:
            last = self._last_s[name]
            if last is None:
                continue
            stale = not self.fresh(name, now_s)
            if stale != self._stale[name]:
                self._stale[name] = stale
                self.went_stale[name] += stale
                changes.append(Change(name, stale, now_s - last))
        return changes

    def snapshot(self) -> dict:
        """For the daemon's record: the limits, how often each input went stale (``position``:
        no fresh position from any source), and which are stale now."""
        m = self.max_ages
        return {"max_age_s": {"position": m.position_s, "attitude": m.attitude_s,
                              "airspeed": m.airspeed_s, "camera": m.camera_s},
                "went_stale": dict(self.went_stale),
                "stale_now": [n for n in INPUTS if self._stale[n]]}
