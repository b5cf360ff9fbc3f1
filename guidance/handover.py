"""Who flies the vehicle: the daemon's one mode state machine, pure (no I/O, no clock).

The daemon commands only while the vehicle is in the profile's control mode (ArduPlane
GUIDED, PX4 OFFBOARD) and never fights the pilot. ``Handover`` is fed the vehicle's
heartbeats and the COMMAND_ACKs of its mode requests, in vehicle seconds, and answers three
questions: ``ask_now`` (send MAV_CMD_DO_SET_MODE now?), ``commanding`` (is the daemon flying
the vehicle: attitude targets and speed and height commands?) and ``streaming`` (send
setpoints at all?). States:

- ``waiting``: no heartbeat from the vehicle yet; nothing is sent.
- ``asking``: the vehicle is not in the mode and the daemon has not had it yet; it streams
  setpoints (PX4 wants them for ``prestream_s`` before it accepts OFFBOARD; ArduPlane ignores
  them outside GUIDED) and asks, then waits for the *heartbeat* to show the mode (an ACK can
  come first), asking again after ``retry_s``, doubling up to ``retry_max_s``: it never gives
  up while the vehicle has not been flown by it.
- ``in_control``: the heartbeat shows the mode: the daemon flies.
- ``released``: the daemon handed the vehicle to the autopilot's own mode itself (a lost
  target's ``rtl`` / ``hand_back``, a ROI NONE: ``release``); like ``pilot`` it sends nothing
  and never asks, until the heartbeat shows the mode again or ``resume`` (a new ROI) makes it
  ask.
- ``pilot``: the vehicle left the mode after the daemon had it (a pilot, a failsafe), or
  ``set_mode`` is off and it was never in it: the daemon stops commanding (and streaming,
  unless ``stream_outside_mode``: PX4 can only be put back in OFFBOARD while setpoints flow,
  and does not fly them outside it) and never asks; it takes back control only when the
  heartbeat shows the mode again.

Each transition returns one line for the log, so each change is said once.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from bridge.profiles import CONTROL_MODE_NAME, AutopilotProfile

WAITING, ASKING, IN_CONTROL, PILOT, RELEASED = "waiting", "asking", "in_control", "pilot", \
    "released"


@dataclass
class Handover:
    mode_name: str                     # "GUIDED", "OFFBOARD": for the log
    set_mode: bool = True              # False: never ask, the pilot selects the mode
    prestream_s: float = 0.0
    stream_outside_mode: bool = False
    retry_s: float = 2.0
    retry_max_s: float = 16.0
    state: str = WAITING
    requests: int = 0
    refusals: int = 0
    entries: int = 0                   # times the vehicle entered the mode under us
    exits: int = 0                     # times it left it
    _next_ask_s: float = 0.0
    _backoff_s: float = field(default=0.0, repr=False)
    _out_since_release: bool = field(default=False, repr=False)

    @classmethod
    def for_profile(cls, profile: AutopilotProfile, set_mode: bool = True) -> Handover:
        """The handover an autopilot profile (``bridge.profiles``) asks for."""
        return cls(CONTROL_MODE_NAME[profile.name], set_mode=set_mode,
                   prestream_s=profile.prestream_s,
                   stream_outside_mode=profile.stream_outside_mode)

    @property
    def commanding(self) -> bool:
        """Attitude targets, speed and height commands go out (and count as flying)."""
        return self.state == IN_CONTROL

    @property
    def streaming(self) -> bool:
        """Setpoints go out (flown only in the mode)."""
        return self.state in (ASKING, IN_CONTROL) or (self.state == PILOT
                                                     and self.stream_outside_mode)

    def snapshot(self) -> dict:
        return {"state": self.state, "requests": self.requests, "refusals": self.refusals,
                "entries": self.entries, "exits": self.exits}

    def on_heartbeat(self, t_s: float, in_mode: bool) -> str | None:
        """A heartbeat of the vehicle at vehicle time ``t_s``; a log line on a transition."""
        before = self.state
        if before == RELEASED:            # back in the mode only once seen out of it
            self._out_since_release |= not in_mode
            if not (in_mode and self._out_since_release):
                return None
        if in_mode:
            self.state = IN_CONTROL
            if before != IN_CONTROL:
                self.entries += 1
                return f"t={t_s:.2f} s: vehicle in {self.mode_name}: commanding"
            return None
        if before == IN_CONTROL:
            self.state = PILOT
            self.exits += 1
            return (f"t={t_s:.2f} s: vehicle left {self.mode_name}: stopped commanding; "
                    f"taking back control only when it returns to {self.mode_name}")
        if before == WAITING:
            if self.set_mode:
                self.state = ASKING
                self._next_ask_s = t_s + self.prestream_s
                self._backoff_s = self.retry_s
                return f"t={t_s:.2f} s: vehicle not in {self.mode_name}: asking for it"
            self.state = PILOT
            return (f"t={t_s:.2f} s: vehicle not in {self.mode_name}: waiting for the pilot "
                    f"to select it (--no-set-mode)")
        return None

    def ask_now(self, t_s: float, streamed_s: float) -> bool:
        """True when a mode request is due at ``t_s``, the setpoints having streamed for
        ``streamed_s`` vehicle seconds; the caller sends it (counted here)."""
        if self.state != ASKING or t_s < self._next_ask_s or streamed_s < self.prestream_s:
            return False
        self.requests += 1
        self._next_ask_s = t_s + self._backoff_s
        self._backoff_s = min(2.0 * self._backoff_s, self.retry_max_s)
        return True

    def release(self) -> None:
        """The daemon hands the vehicle back (it asks for the autopilot's own mode itself);
        a heartbeat still in the mode, sent before the switch, does not take it back."""
        self.state = RELEASED
        self._out_since_release = False

    def resume(self, t_s: float) -> None:
        """Take the vehicle again (a new ROI): ask for the mode from ``t_s`` on."""
        if self.state in (RELEASED, PILOT) and self.set_mode:
            self.state = ASKING
            self._next_ask_s = t_s + self.prestream_s
            self._backoff_s = self.retry_s

    def on_ack(self, accepted: bool) -> None:
        """The COMMAND_ACK of a mode request; the heartbeat, not the ACK, ends the wait."""
        if not accepted:
            self.refusals += 1
