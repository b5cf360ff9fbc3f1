"""When the daemon's mission starts: on the camera's frame grid.

The planner's observation at step k+1 is the frame taken at the end of step k, before the next
command starts (``guidance.planner.cost``), so the plan instants must be frame instants. On the
vehicle's own link (the bundled sim-vehicle) they are: its frames are on the grid of its first
position. A camera of its own (``guidance --camera URL``) keeps its own phase: the mission
starts at its first frame. Seen on ArduPlane SITL before this rule: plans at 217.56 + 2k s,
frames at 218.0 + 2k s, so each frame was taken 0.44 s into the next bank, a roll the plan never
assumed (|roll - planned bank| at the frames: median 33 deg; 0.3 deg with the rule, seed 0).
Without a frame within ``FIRST_FRAME_PERIODS`` frame periods of the first position the
mission starts all the same, off the camera's grid (and says so). Pure: vehicle seconds in,
a start time out.
"""

from __future__ import annotations

from collections.abc import Callable

FIRST_FRAME_PERIODS = 2.0


class MissionStart:
    """The start rule for a daemon whose camera is apart or not (``camera_apart()``, asked at
    each decision: the daemon's command line opens the camera's link after the daemon is
    made)."""

    def __init__(self, camera_apart: Callable[[], bool], frame_period_s: float):
        self._camera_apart = camera_apart
        self.wait_s = FIRST_FRAME_PERIODS * frame_period_s
        self.ready_s: float | None = None      # the first position the mission could start at

    @property
    def camera_apart(self) -> bool:
        return self._camera_apart()

    def on_position(self, t_s: float) -> tuple[float, str] | None:
        """(start time, why) at a position at ``t_s`` (not held, not started), or None: wait."""
        if not self.camera_apart:
            return t_s, "first position from the vehicle"
        if self.ready_s is None:
            self.ready_s = t_s
        elif t_s - self.ready_s > self.wait_s:
            return t_s, f"no camera frame {self.wait_s:g} s after the first position; plans " \
                        "off the camera's frame grid"
        return None

    def on_frame(self, t_s: float) -> tuple[float, str] | None:
        """(start time, why) at a frame at ``t_s`` once a position is known (not held, not
        started), or None: the position rule decides."""
        if not self.camera_apart or self.ready_s is None:
            return None
        return t_s, "first camera frame: plans on its grid"
