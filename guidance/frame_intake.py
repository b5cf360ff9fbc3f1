"""The daemon's camera input: frame pieces in, frames the camera could have taken out. Pure.

The tracker believes a frame's footprint (with negative information, "looked there and saw
nothing" moves a track), so a frame no camera could have taken must not reach it: one empty
DETECTION_FRAME with a 180 km footprint, a hundred a second, threw a track 15,000 km away.
Every frame is checked against the camera's pose at its time (``FrameGate``):

- the pose the header gives must be the vehicle's at the frame's time, as the daemon's own
  telemetry has it (``pose_at``: the position sample at or before that time, carried to it
  at its speed and course, and the measured height): within ``position_tol_m`` and
  ``height_tol_m``; with no position sample within ``MAX_POSE_GAP_S`` before the frame's time
  the frame cannot be checked and is dropped (a frame stamped far ahead or far back);
- the footprint must be the one the camera model gives at that pose (``footprint_corners_rpy``
  with the configured camera) within ``footprint_tol_m`` plus ``footprint_tol_frac`` of each
  corner's distance from the camera (the pose comes as float32);
- each detection must lie inside the footprint, up to ``margin_sd`` standard deviations of its
  own covariance (a target at the edge of the view, measured with noise) plus
  ``footprint_tol_m``: inside the footprint is also in range.

A header is checked when it arrives, before it takes a place among the frames being assembled
(``bridge.detections.FrameAssembler``), so an impossible header never holds a real frame up.
``FrameIntake.add`` returns the tracker's ``Frame`` or None; a dropped frame is counted by why
(``dropped``) and the first one said (``notes``), with what to check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge.detections import AssembledFrame, DetectionFrameHeader, FrameAssembler
from guidance.models.camera import CameraGeometry, NoFootprint, footprint_corners_rpy
from guidance.models.frame import Frame

MAX_POSE_GAP_S = 1.0        # vehicle s from the position sample to the frame's time


@dataclass(frozen=True)
class CameraAt:
    """The vehicle's camera position at an instant, from its telemetry: local north and east
    (m), height above home (m; None when not measured)."""

    north_m: float
    east_m: float
    height_m: float | None


def pose_at(vehicle, t_s: float) -> CameraAt | None:
    """Where ``vehicle`` (a ``guidance.vehicle_state.VehicleState``) was at ``t_s``: its sample
    at or before ``t_s`` carried to it, ``n = n0 + V cos(chi) dt``, ``e = e0 + V sin(chi) dt``;
    None without a sample within ``MAX_POSE_GAP_S`` before it."""
    s = vehicle.sample_at(t_s)
    if s is None or t_s - s.t_s > MAX_POSE_GAP_S:
        return None
    dt = t_s - s.t_s
    return CameraAt(s.north_m + s.speed_m_s * math.cos(s.course_rad) * dt,
                    s.east_m + s.speed_m_s * math.sin(s.course_rad) * dt, vehicle.height_m(t_s))


def outside_m(points_ne_m: np.ndarray, corners_ne_m: np.ndarray) -> np.ndarray:
    """(n,) how far each point (n, 2) lies outside a convex quad (4, 2), either winding: the
    largest signed distance past an edge line, ``max_i n_i . (p - a_i)`` with ``n_i`` the
    outward unit normal of edge i (0 inside; at most the distance to the quad)."""
    a = corners_ne_m
    edges = np.roll(a, -1, axis=0) - a                           # (4, 2) a_{i+1} - a_i
    area2 = np.sum(a[:, 0] * np.roll(a[:, 1], -1) - np.roll(a[:, 0], -1) * a[:, 1])
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)      # right of each edge
    if area2 < 0.0:
        normals = -normals                                       # clockwise: left is out
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d = np.einsum("ik,nik->ni", normals, points_ne_m[:, None, :] - a[None, :, :])
    return np.maximum(d.max(axis=1), 0.0) if len(d) else np.zeros(0)


@dataclass(frozen=True)
class FrameGate:
    geometry: CameraGeometry
    position_tol_m: float = 30.0        # camera against the vehicle's position, horizontal
    height_tol_m: float = 30.0          # and vertical
    footprint_tol_m: float = 2.0        # each corner against the pose's own footprint ...
    footprint_tol_frac: float = 0.02    # ... plus this share of its distance from the camera
    margin_sd: float = 6.0              # a detection outside the footprint, in its own sigmas

    @classmethod
    def for_camera(cls, camera) -> FrameGate:
        """The gate for the configured camera (``cfg.camera``)."""
        return cls(CameraGeometry.from_sensor(camera.sensor_width_mm, camera.sensor_height_mm,
                                              camera.focal_length_mm))

    def header_problem(self, h: DetectionFrameHeader, at: CameraAt | None) -> tuple | None:
        """(kind, why) if no camera at its pose could have taken this frame; else None."""
        if at is None:
            return "no_pose", "no position of the vehicle at the frame's time"
        off = math.hypot(h.camera_north_m - at.north_m, h.camera_east_m - at.east_m)
        if off > self.position_tol_m:
            return "pose", f"the camera is {off:.0f} m from the vehicle's position"
        if at.height_m is not None and abs(h.camera_height_m - at.height_m) > self.height_tol_m:
            return "pose", (f"the camera's height {h.camera_height_m:.0f} m is not the "
                            f"vehicle's {at.height_m:.0f} m")
        g = self.geometry
        try:
            model = footprint_corners_rpy(h.camera_north_m, h.camera_east_m, h.camera_height_m,
                                          h.roll_rad, h.pitch_rad, h.yaw_rad, g.tan_half_w,
                                          g.tan_half_h)
        except NoFootprint as e:
            return "footprint", f"its pose sees no footprint ({e})"
        cam = np.array([h.camera_north_m, h.camera_east_m])
        err = np.linalg.norm(np.asarray(h.footprint_ne_m) - model, axis=1)          # (4,)
        tol = self.footprint_tol_m + self.footprint_tol_frac * np.linalg.norm(model - cam, axis=1)
        if np.any(err > tol):
            return "footprint", (f"its footprint is {err.max():.0f} m from the camera model's "
                                 f"at its pose (camera.* must be the camera's)")
        return None

    def detections_problem(self, frame: AssembledFrame) -> tuple | None:
        """(kind, why) if a detection lies outside the frame's footprint; else None."""
        if not frame.detections:
            return None
        pos = np.array([d.pos_ne_m for d in frame.detections])                    # (n, 2)
        sd = np.sqrt([np.linalg.eigvalsh(d.cov_ne_m2_matrix).max() for d in frame.detections])
        out = outside_m(pos, np.asarray(frame.header.footprint_ne_m))
        worst = int(np.argmax(out - self.margin_sd * sd))
        if out[worst] > self.margin_sd * sd[worst] + self.footprint_tol_m:
            return "detections", (f"a detection lies {out[worst]:.0f} m outside its footprint "
                                  f"({out[worst] / sd[worst]:.0f} sd)")
        return None


class FrameIntake:
    """DETECTION_FRAME and DETECTION pieces in (``add``), the checked frames out."""

    def __init__(self, gate: FrameGate):
        self.gate = gate
        self.assembler = FrameAssembler()
        self.dropped: dict[str, int] = {}         # kind -> frames dropped as impossible
        self.notes: list[str] = []                # for the log, said once
        self._said = False

    def reset(self) -> None:
        """A reboot: frames being assembled belong to the old boot."""
        self.assembler = FrameAssembler()

    def add(self, part, t_s: float | None = None, at: CameraAt | None = None) -> Frame | None:
        """A frame piece; a header with its time on the timeline and the vehicle's camera
        position then (``pose_at``). The tracker's frame when one is complete and possible."""
        if isinstance(part, DetectionFrameHeader):
            problem = self.gate.header_problem(part, at)
            if problem is not None:
                self._drop(t_s, problem)
                return None
        done = self.assembler.add(part, t_s)
        if done is None or done.t_s is None:
            return None
        problem = self.gate.detections_problem(done)
        if problem is not None:
            self._drop(done.t_s, problem)
            return None
        return done.to_tracker_frame(done.t_s)

    def _drop(self, t_s: float | None, problem: tuple) -> None:
        kind, why = problem
        self.dropped[kind] = self.dropped.get(kind, 0) + 1
        if not self._said:
            self._said = True
            at = "" if t_s is None else f"t={t_s:.2f} s: "
            self.notes.append(f"{at}dropped a camera frame no camera could have taken: {why}; "
                              f"such frames are counted (frames_dropped), not said again")

    def snapshot(self) -> dict:
        return {**self.assembler.snapshot(), "dropped": dict(self.dropped)}
