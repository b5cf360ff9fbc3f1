"""The daemon's settings (from its command line) and its counters (into its record)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class DaemonSettings:
    profile: str = "ardupilot"
    target_system: int = 1
    target_component: int = 1
    command_rate_hz: float = 10.0
    heartbeat_period_s: float = 1.0
    stale_after_s: float = 1.5            # wall
    frame_wait_s: float = 0.2             # vehicle
    set_mode: bool = True
    request_rates: bool = True
    refresh_s: float = 10.0               # vehicle seconds between repeats of speed/height
    bank_slew_deg_s: float = 0.0          # > 0: the commanded bank moves at most this fast
    bank_lead_s: float = 0.0              # command the plan's bank this much early (vehicle s)
    status_every_s: float = 50.0          # vehicle seconds between status lines
    plan_in_thread: bool = False          # plans on a thread of their own (the daemon's CLI:
                                          # on); off, the loop waits for each (repeatable)


@dataclass
class DaemonCounters:
    commands_sent: int = 0                # SET_ATTITUDE_TARGET
    other_commands_sent: int = 0          # COMMAND_LONG / COMMAND_INT
    acks: dict = field(default_factory=dict)          # "command:result" -> count
    rejected_fields: dict = field(default_factory=dict)
    frames: int = 0
    frames_rejected: int = 0
    stale_events: int = 0
    reboots: int = 0
    skipped_plans: int = 0
    plans_without_frame: int = 0          # planned after frame_wait_s without that frame
    other_component: dict = field(default_factory=dict)   # component -> messages ignored

    def ack(self, command: int, result: int) -> None:
        key = f"{command}:{result}"
        self.acks[key] = self.acks.get(key, 0) + 1
