"""The camera node's pure core: the camera at a measured pose, pose samples, the world.

Pure functions and small objects, no sockets and no wall clock (``sim_vehicle.camera_node``
is the loop and says why the choices below were made):

- ``CameraPose``: where the camera is and how it points at one instant, in the vehicle's local
  NED frame (north, east, height above the ground plane z = 0, roll, pitch, yaw).
- the ground footprint at any roll, pitch and yaw is the shared camera model's
  (``guidance.models.camera.footprint_corners_rpy``, which the daemon checks frames with).
- ``PoseCamera``: ``sim_vehicle.world.Camera`` (one copy of its noise, detection and clutter
  models and of their random draws) with the visibility test and footprint taken at the full
  pose instead of ``scenario.altitude_m``, pitch 0 and yaw = heading.
- ``SampleBuffer``: the recent samples of one telemetry stream and their linear interpolation
  at an instant, refusing instants not bracketed by samples within ``max_gap_s``.
- ``CameraCore``: decoded telemetry in (``feed``), frames out (``poll``): the targets placed
  about the vehicle, the frame grid on vehicle time, the truth record.
"""

from __future__ import annotations

import bisect
import logging
import math
from dataclasses import dataclass

import numpy as np

from bridge.clock import VehicleClock
from guidance.config import Config
from guidance.cue import Prior
from guidance.models.camera import (  # noqa: F401  (re-exported: the camera node's API)
    NoFootprint,
    body_ray_to_ned,
    footprint_corners_rpy,
    in_fov,
)
from sim_vehicle.world import Camera, make_scenario, step_targets

log = logging.getLogger("camera-node")

MAX_POSE_GAP_S = 0.2                # vehicle s between a frame instant and its pose samples
MIN_HEIGHT_M = 10.0                 # below it (on the runway) no frames
HEIGHT_MISMATCH_WARN_M = 5.0
PATH_EVERY_S = 0.5                  # the record's UAV path


@dataclass(frozen=True)
class CameraPose:
    """The camera at one instant: local NED position, height above ground, attitude (rad).

    ``north_m``/``east_m``: the vehicle's LOCAL_POSITION_NED about its EKF origin; the ground
    is the plane ``down = 0`` of that frame, ``height_m`` above it. Roll, pitch, yaw are
    ATTITUDE's (aerospace 3-2-1, yaw clockwise from north). ``speed_m_s``: ground speed.
    """

    t_s: float
    north_m: float
    east_m: float
    height_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    speed_m_s: float = 0.0

    def uav_list(self) -> list[float]:
        """The record's UAV row, as the sim-vehicle's: [north, east, speed, heading, bank]."""
        return [self.north_m, self.east_m, self.speed_m_s, self.yaw_rad, self.roll_rad]


class PoseCamera(Camera):
    """``sim_vehicle.world.Camera`` at a measured pose (``CameraPose``).

    ``observe(pose, targets, t_s, rng)`` is the inherited one: the same noise, detection and
    clutter models and the same random draws in the same order; only visibility and the
    footprint are taken at the pose's height, roll, pitch and yaw. With ``height_m =
    scenario.altitude_m``, pitch 0, roll = bank and yaw = heading it gives the bundled sim's
    frames bit for bit.
    """

    def __init__(self, cfg: Config):
        super().__init__(cfg)
        self.altitude_m = None          # the height is the pose's, never the configuration's

    def footprint(self, pose: CameraPose) -> np.ndarray:
        return footprint_corners_rpy(pose.north_m, pose.east_m, pose.height_m, pose.roll_rad,
                                     pose.pitch_rad, pose.yaw_rad, self.geo.tan_half_w,
                                     self.geo.tan_half_h)

    def visible(self, pose: CameraPose, targets: np.ndarray) -> np.ndarray:
        """(n,) which targets are in view: the exact projective test at the full attitude."""
        return np.array([
            in_fov(t[0] - pose.north_m, t[1] - pose.east_m, pose.height_m, pose.roll_rad,
                   pose.pitch_rad, pose.yaw_rad, self.geo.tan_half_w, self.geo.tan_half_h)
            for t in targets], dtype=bool)


class SampleBuffer:
    """Recent samples ``(t_s, values (k,))`` of one stream, kept in time order.

    ``angle_index``: indices of values that are angles (interpolated the short way round and
    wrapped to [-pi, pi]).
    """

    def __init__(self, angle_index: tuple[int, ...] = (), keep: int = 64):
        self.angle_index = angle_index
        self.keep = keep
        self.t: list[float] = []
        self.v: list[tuple[float, ...]] = []

    def add(self, t_s: float, values: tuple[float, ...]) -> None:
        i = bisect.bisect_right(self.t, t_s)
        if i > 0 and self.t[i - 1] == t_s:          # a duplicate stamp: the newer one wins
            self.v[i - 1] = values
            return
        self.t.insert(i, t_s)
        self.v.insert(i, values)
        if len(self.t) > self.keep:
            del self.t[0], self.v[0]

    def clear(self) -> None:
        self.t.clear()
        self.v.clear()

    @property
    def newest_s(self) -> float | None:
        return self.t[-1] if self.t else None

    def covers(self, t_s: float) -> bool:
        """A sample at or after ``t_s`` has arrived (the instant can be bracketed now)."""
        return bool(self.t) and self.t[-1] >= t_s

    def at(self, t_s: float, max_gap_s: float) -> tuple[float, ...] | None:
        """The values at ``t_s``, linear between the samples bracketing it; None unless both
        are within ``max_gap_s`` of it (a sample exactly at ``t_s`` is used alone).

        ``v = v0 + w (v1 - v0)``, ``w = (t - t0) / (t1 - t0)``; angles: ``v1 - v0`` wrapped.
        """
        i = bisect.bisect_left(self.t, t_s)          # t[i-1] < t_s <= t[i]
        if i < len(self.t) and self.t[i] == t_s:
            return self.v[i]
        if i == 0 or i == len(self.t):
            return None
        t0, t1 = self.t[i - 1], self.t[i]
        if t_s - t0 > max_gap_s or t1 - t_s > max_gap_s:
            return None
        w = (t_s - t0) / (t1 - t0)
        v0, v1 = self.v[i - 1], self.v[i]
        out = []
        for k, (a, b) in enumerate(zip(v0, v1, strict=True)):
            if k in self.angle_index:
                out.append(math.remainder(a + w * math.remainder(b - a, 2 * math.pi),
                                          2 * math.pi))
            else:
                out.append(a + w * (b - a))
        return tuple(out)


@dataclass
class CoreCounters:
    frames: int = 0
    skipped_stale: int = 0           # no pose sample within MAX_POSE_GAP_S of the instant
    skipped_low: int = 0             # height below MIN_HEIGHT_M
    skipped_attitude: int = 0        # a corner ray missed the ground
    reboots: int = 0
    reordered_samples: int = 0       # a sample older than its stream's newest
    height_mismatch_m_max: float = 0.0


@dataclass(frozen=True)
class FrameOut:
    """One frame to send: the tracker frame (t_s in boot seconds), its sequence, the pose."""

    frame: object
    frame_seq: int
    pose: object
    detected: np.ndarray


class CameraCore:
    """The camera's pure core: pose samples in, frames out; no sockets, no wall clock.

    ``feed(value)`` takes decoded telemetry (``bridge.codec`` Attitude, LocalPosition,
    GlobalPosition, SystemTime); ``poll()`` returns the frames whose instants are decided.
    Random draws: the scenario first, then each frame's, from one ``default_rng(seed)``.
    """

    def __init__(self, cfg, seed: int, duration_s: float | None = None,
                 max_gap_s: float = MAX_POSE_GAP_S, min_height_m: float = MIN_HEIGHT_M):

        self.cfg, self.seed, self.duration_s = cfg, seed, duration_s
        self.max_gap_s, self.min_height_m = max_gap_s, min_height_m
        self.rng = np.random.default_rng(seed)
        self.scenario = make_scenario(cfg, self.rng)
        self.camera = PoseCamera(cfg)
        self.frame_period_s = cfg.camera.frame_period_s
        self.step_s = cfg.planner.step_s
        self.clock = VehicleClock()
        self.att = SampleBuffer(angle_index=(0, 1, 2))     # roll, pitch, yaw
        self.pos = SampleBuffer()                          # north, east, down, vn, ve
        self.counters = CoreCounters()
        self.boot_zero_s = 0.0             # timeline = boot + boot_zero (changes on reboot)
        self.placed_s: float | None = None  # timeline instant the targets were placed
        self.offset_ne_m = (0.0, 0.0)
        self.targets: np.ndarray | None = None
        self.targets_t_s = 0.0
        self.next_frame_s: float | None = None
        self.next_step_s: float | None = None
        self.first_frame_s: float | None = None
        self.frame_seq = 0
        self.detections = np.zeros(len(self.scenario.targets), dtype=int)
        self.relative_alt_m: float | None = None
        self.done = False
        self._next_path_s = -math.inf
        self.record: dict = {"path": [], "steps": [], "frames": []}

    def warm_up(self) -> None:
        """Call the compiled models once (their first call loads or compiles them, which
        would stall the loop while telemetry piles up), on a spare random stream."""
        pose = CameraPose(0.0, 0.0, 0.0, 100.0, 0.1, 0.05, 0.2)
        spare = np.random.default_rng(0)
        self.camera.observe(pose, self.scenario.targets, 0.0, spare)
        self.camera.observe(CameraPose(0.0, 0.0, 0.0, 100.0, 0.1, 0.0, 0.2),
                            self.scenario.targets, 0.0, spare)

    # ---- input ----------------------------------------------------------------------------
    def feed(self, value) -> None:
        """One decoded telemetry value; FieldError (bad stamp) propagates to be counted."""
        kind = type(value).__name__
        if kind not in ("Attitude", "LocalPosition", "GlobalPosition", "SystemTime"):
            return
        reading = self.clock.update(value.time_boot_s)
        if reading.rebooted:
            self._reboot(reading)
        t = reading.t_s
        if kind == "Attitude":
            self._add(self.att, t, (value.roll_rad, value.pitch_rad, value.yaw_rad))
        elif kind == "LocalPosition":
            self._add(self.pos, t, (value.north_m, value.east_m, value.down_m, value.vn_m_s,
                                    value.ve_m_s))
            if self.placed_s is None:
                self._place(t, value.north_m, value.east_m)
            if t >= self._next_path_s:
                self.record["path"].append([t - self.boot_zero_s, value.north_m, value.east_m])
                self._next_path_s = t + PATH_EVERY_S - 1e-9
            if self.relative_alt_m is not None:
                self._compare_height(-value.down_m)
        elif kind == "GlobalPosition":
            self.relative_alt_m = value.relative_alt_m

    def _add(self, buf, t: float, values: tuple) -> None:
        if buf.newest_s is not None and t < buf.newest_s:
            self.counters.reordered_samples += 1          # inserted in time order all the same
        buf.add(t, values)

    def _compare_height(self, height_m: float) -> None:
        d = abs(height_m - self.relative_alt_m)
        if d > self.counters.height_mismatch_m_max:
            if d > HEIGHT_MISMATCH_WARN_M >= self.counters.height_mismatch_m_max:
                log.warning("height above the EKF origin (-z, used) and relative_alt (above "
                            "home) differ by %.1f m", d)
            self.counters.height_mismatch_m_max = d

    def _reboot(self, reading) -> None:
        """The vehicle rebooted: its old samples mean nothing; re-align the grid to the new
        boot and carry the world on (targets keep moving on the monotonic timeline)."""
        self.counters.reboots += 1
        log.info("vehicle time went back to %.2f s: the vehicle rebooted", reading.boot_s)
        self.att.clear()
        self.pos.clear()
        self.boot_zero_s = reading.t_s - reading.boot_s
        if self.placed_s is not None:
            self.next_frame_s = self._grid_after(reading.t_s, self.frame_period_s)
            self.next_step_s = self._grid_after(reading.t_s, self.step_s)

    def _grid_after(self, t_s: float, period_s: float) -> float:
        """The first instant ``boot_zero + k period`` at or after ``t_s``."""
        k = math.ceil((t_s - self.boot_zero_s) / period_s - 1e-9)
        return self.boot_zero_s + k * period_s

    def _place(self, t_s: float, north_m: float, east_m: float) -> None:
        """Targets and tracks translated from the generator's origin to the UAV's position."""
        shift = np.array([north_m, east_m, 0.0, 0.0])
        self.placed_s = t_s
        self.offset_ne_m = (north_m, east_m)
        self.targets = self.scenario.targets + shift
        self.targets_t_s = t_s
        self.next_frame_s = self._grid_after(t_s, self.frame_period_s)
        self.next_step_s = self._grid_after(t_s, self.step_s)
        log.info("t=%.2f s: %d target(s) placed about the UAV at north %.1f m, east %.1f m",
                 t_s - self.boot_zero_s, len(self.targets), north_m, east_m)

    def prior(self):
        """The initial tracks as a cue, in the local frame, at the placement's boot time."""
        if self.placed_s is None:
            return None
        shift = np.array([*self.offset_ne_m, 0.0, 0.0])
        return Prior(self.scenario.track_means + shift, self.scenario.track_covs,
                     self.placed_s - self.boot_zero_s)

    # ---- output ---------------------------------------------------------------------------
    def pose_at(self, t_s: float):
        """The ``CameraPose`` at timeline instant ``t_s``, or None if a stream is stale."""
        a = self.att.at(t_s, self.max_gap_s)
        p = self.pos.at(t_s, self.max_gap_s)
        if a is None or p is None:
            return None
        return CameraPose(t_s - self.boot_zero_s, p[0], p[1], -p[2], a[0], a[1], a[2],
                          math.hypot(p[3], p[4]))

    def _decidable(self, t_s: float) -> bool:
        now = self.clock.now_s
        if self.att.covers(t_s) and self.pos.covers(t_s):
            return True
        return now is not None and now >= t_s + self.max_gap_s

    def _truth_at(self, t_s: float) -> np.ndarray:
        if t_s != self.targets_t_s:
            self.targets = step_targets(self.targets, t_s - self.targets_t_s)
            self.targets_t_s = t_s
        return self.targets

    def poll(self) -> list[FrameOut]:
        """Frames (and record steps) of every instant that can be decided now, in order."""
        out: list[FrameOut] = []
        while self.placed_s is not None and not self.done:
            t = min(self.next_frame_s, self.next_step_s)
            if self.first_frame_s is not None and self.duration_s is not None \
                    and t >= self.first_frame_s + self.duration_s - 1e-9:
                self.done = True
                break
            if not self._decidable(t):
                break
            pose = self.pose_at(t)
            truth = self._truth_at(t)
            boot_t = t - self.boot_zero_s
            if self.next_step_s == t:
                self.record["steps"].append({
                    "t_s": boot_t, "uav": None if pose is None else pose.uav_list(),
                    "height_m": None if pose is None else pose.height_m,
                    "pitch_rad": None if pose is None else pose.pitch_rad,
                    "targets": truth.tolist()})
                self.next_step_s = self.boot_zero_s + round(
                    (t - self.boot_zero_s) / self.step_s + 1) * self.step_s
            if self.next_frame_s == t:
                f = self._frame(t, boot_t, pose, truth)
                if f is not None:
                    out.append(f)
                self.next_frame_s = self.boot_zero_s + round(
                    (t - self.boot_zero_s) / self.frame_period_s + 1) * self.frame_period_s
        if self.first_frame_s is not None and self.duration_s is not None and \
                self.clock.now_s >= self.first_frame_s + self.duration_s:
            self.done = True
        return out

    def _frame(self, t: float, boot_t: float, pose, truth) -> FrameOut | None:
        c = self.counters
        if pose is None:
            c.skipped_stale += 1
            if c.skipped_stale <= 3 or c.skipped_stale % 100 == 0:
                log.info("t=%.2f s: no fresh pose (%d frames skipped so far)", boot_t,
                         c.skipped_stale)
            return None
        if pose.height_m < self.min_height_m:
            c.skipped_low += 1
            return None
        try:
            self.camera.footprint(pose)              # before any random draw of the frame
        except NoFootprint as e:
            c.skipped_attitude += 1
            log.info("t=%.2f s: no frame: %s", boot_t, e)
            return None
        frame, detected = self.camera.observe(pose, truth, boot_t, self.rng)
        if self.first_frame_s is None:
            self.first_frame_s = t
        seq = self.frame_seq
        self.frame_seq += 1
        c.frames += 1
        self.detections += detected
        self.record["frames"].append({
            "t_s": boot_t, "frame_seq": seq, "detected": detected.tolist(),
            "footprint_ne_m": frame.footprint_ne_m.tolist(),
            "n_detections": int(len(frame.positions_ne_m)),
            "pose": [pose.north_m, pose.east_m, pose.height_m, pose.roll_rad, pose.pitch_rad,
                     pose.yaw_rad]})
        return FrameOut(frame, seq, pose, detected)

    def summary(self) -> dict:
        c = self.counters
        now = self.clock.now_s
        return {
            "seed": self.seed, "t_s": None if now is None else now - self.boot_zero_s,
            "frames": c.frames, "detections": self.detections.tolist(),
            "observed_pct": [float(100.0 * d / max(c.frames, 1)) for d in self.detections],
            "first_frame_s": None if self.first_frame_s is None
            else self.first_frame_s - self.boot_zero_s,
            "placed_t_s": None if self.placed_s is None else self.placed_s - self.boot_zero_s,
            "placement_ne_m": list(self.offset_ne_m),
            "truth_t0": None if self.placed_s is None else {
                "t_s": self.placed_s - self.boot_zero_s,
                "targets": (self.scenario.targets
                            + np.array([*self.offset_ne_m, 0, 0])).tolist()},
            "skipped_stale": c.skipped_stale, "skipped_low": c.skipped_low,
            "skipped_attitude": c.skipped_attitude, "reboots": c.reboots,
            "reordered_samples": c.reordered_samples,
            "height_mismatch_m_max": c.height_mismatch_m_max,
            "height_source": "-LOCAL_POSITION_NED.z",
            # the sim-vehicle's keys that only a vehicle knows (guidance.sitl.summarise reads them)
            "energy_wh": None, "loiter_entries": None, "stalls": None,
        }
