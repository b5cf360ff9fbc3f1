"""The fovtrack dialect's camera messages: DETECTION_FRAME and its DETECTIONs.

One camera frame goes out as a DETECTION_FRAME (the footprint looked at and the camera pose)
followed by ``det_count`` DETECTIONs; ``FrameAssembler`` joins them on the receiving side, in
any arrival order, into the ``guidance.models.Frame`` the tracker takes. A frame with a piece
missing is dropped whole: a lost DETECTION must not become "looked and saw nothing".
"""

from __future__ import annotations

import math
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from bridge.dialect import fovtrack as mavlink
from bridge.fields import (
    MAX_HEIGHT_M,
    MAX_LOCAL_M,
    MAX_VARIANCE_M2,
    FieldError,
    angle,
    boot_us,
    finite,
    ranged,
    us_to_boot_s,
    wrap_pi,
)
from guidance.models.frame import Frame


@dataclass(frozen=True, eq=False)
class DetectionFrameHeader:
    """DETECTION_FRAME: the footprint looked at, (4, 2) north/east corners, and the camera pose.

    With the pose a receiver can rerun the projective test (``guidance.models.camera.in_fov``)
    instead of trusting the corners; on flat ground both agree.
    """

    time_boot_s: float
    frame_seq: int
    det_count: int
    footprint_ne_m: np.ndarray  # (4, 2), read-only
    camera_north_m: float
    camera_east_m: float
    camera_height_m: float
    roll_rad: float
    pitch_rad: float
    yaw_rad: float


@dataclass(frozen=True)
class DetectionReport:
    """DETECTION: one unlabeled ground detection with its 2x2 covariance."""

    time_boot_s: float
    frame_seq: int
    index: int
    north_m: float
    east_m: float
    cov_nn_m2: float
    cov_ne_m2: float
    cov_ee_m2: float
    score: float

    @property
    def pos_ne_m(self) -> np.ndarray:
        return np.array([self.north_m, self.east_m])

    @property
    def cov_ne_m2_matrix(self) -> np.ndarray:
        return np.array([[self.cov_nn_m2, self.cov_ne_m2], [self.cov_ne_m2, self.cov_ee_m2]])


def _check_quad(mt: str, corners: np.ndarray) -> None:
    """A convex, non-degenerate quadrilateral (either winding), as points_in_quad needs."""
    cross = []
    for i in range(4):
        a, b, c = corners[i], corners[(i + 1) % 4], corners[(i + 2) % 4]
        cross.append((b[0] - a[0]) * (c[1] - b[1]) - (b[1] - a[1]) * (c[0] - b[0]))
    if not (all(x > 0 for x in cross) or all(x < 0 for x in cross)):
        raise FieldError(mt, "fp_north/fp_east", corners.tolist(),
                         "footprint is not a convex quadrilateral")


def decode_detection_frame(msg) -> DetectionFrameHeader:
    mt = "DETECTION_FRAME"
    m = MAX_LOCAL_M
    fp = np.array([[ranged(mt, f"fp_north[{i}]", n, -m, m), ranged(mt, f"fp_east[{i}]", e, -m, m)]
                   for i, (n, e) in enumerate(zip(msg.fp_north, msg.fp_east, strict=True))])
    _check_quad(mt, fp)
    fp.setflags(write=False)
    return DetectionFrameHeader(
        time_boot_s=us_to_boot_s(mt, msg.time_usec), frame_seq=msg.frame_seq,
        det_count=msg.det_count, footprint_ne_m=fp,
        camera_north_m=ranged(mt, "cam_north", msg.cam_north, -m, m),
        camera_east_m=ranged(mt, "cam_east", msg.cam_east, -m, m),
        camera_height_m=ranged(mt, "cam_height", msg.cam_height, 0.0, MAX_HEIGHT_M),
        roll_rad=angle(mt, "roll", msg.roll, math.pi),
        pitch_rad=angle(mt, "pitch", msg.pitch, math.pi / 2),
        yaw_rad=wrap_pi(angle(mt, "yaw", msg.yaw, 2 * math.pi)))


def decode_detection(msg) -> DetectionReport:
    mt = "DETECTION"
    m, v = MAX_LOCAL_M, MAX_VARIANCE_M2
    nn = ranged(mt, "cov_nn", msg.cov_nn, 0.0, v)
    ee = ranged(mt, "cov_ee", msg.cov_ee, 0.0, v)
    ne = ranged(mt, "cov_ne", msg.cov_ne, -v, v)
    if nn <= 0.0 or ee <= 0.0 or nn * ee - ne * ne <= 0.0:     # SPD: det = nn ee - ne^2 > 0
        raise FieldError(mt, "cov", (nn, ne, ee), "covariance is not positive definite")
    return DetectionReport(
        time_boot_s=us_to_boot_s(mt, msg.time_usec), frame_seq=msg.frame_seq, index=msg.index,
        north_m=ranged(mt, "x", msg.x, -m, m), east_m=ranged(mt, "y", msg.y, -m, m),
        cov_nn_m2=nn, cov_ne_m2=ne, cov_ee_m2=ee, score=ranged(mt, "score", msg.score, 0.0, 1.0))


def encode_detection_frame(time_boot_s: float, frame_seq: int, det_count: int,
                           footprint_ne_m: np.ndarray, camera_north_m: float,
                           camera_east_m: float, camera_height_m: float, roll_rad: float,
                           pitch_rad: float, yaw_rad: float):
    mt = "DETECTION_FRAME"
    fp = np.asarray(footprint_ne_m, dtype=float)
    if fp.shape != (4, 2):
        raise FieldError(mt, "footprint_ne_m", fp.shape, "must be (4, 2)")
    for i in range(4):
        finite(mt, f"fp_north[{i}]", fp[i, 0])
        finite(mt, f"fp_east[{i}]", fp[i, 1])
    if not 0 <= det_count <= 255:
        raise FieldError(mt, "det_count", det_count, "outside [0, 255]")
    return mavlink.MAVLink_detection_frame_message(
        boot_us(mt, time_boot_s), frame_seq % 2**32, det_count,
        fp[:, 0].tolist(), fp[:, 1].tolist(), finite(mt, "camera_north_m", camera_north_m),
        finite(mt, "camera_east_m", camera_east_m),
        ranged(mt, "camera_height_m", camera_height_m, 0.0, MAX_HEIGHT_M),
        angle(mt, "roll_rad", roll_rad, math.pi), angle(mt, "pitch_rad", pitch_rad, math.pi / 2),
        wrap_pi(finite(mt, "yaw_rad", yaw_rad)))


def encode_detection(time_boot_s: float, frame_seq: int, index: int, pos_ne_m: Sequence[float],
                     cov_ne_m2: np.ndarray, score: float = 1.0):
    mt = "DETECTION"
    c = np.asarray(cov_ne_m2, dtype=float)
    if c.shape != (2, 2):
        raise FieldError(mt, "cov_ne_m2", c.shape, "must be (2, 2)")
    if not 0 <= index <= 255:
        raise FieldError(mt, "index", index, "outside [0, 255]")
    return mavlink.MAVLink_detection_message(
        boot_us(mt, time_boot_s), frame_seq % 2**32, index,
        finite(mt, "north_m", pos_ne_m[0]), finite(mt, "east_m", pos_ne_m[1]),
        finite(mt, "cov_nn", c[0, 0]), finite(mt, "cov_ne", 0.5 * (c[0, 1] + c[1, 0])),
        finite(mt, "cov_ee", c[1, 1]), ranged(mt, "score", score, 0.0, 1.0))


def encode_frame(frame: Frame, frame_seq: int, camera_north_m: float, camera_east_m: float,
                 camera_height_m: float, roll_rad: float, pitch_rad: float, yaw_rad: float,
                 scores: Sequence[float] | None = None) -> list:
    """A ``guidance.models.Frame`` as its DETECTION_FRAME followed by its DETECTIONs.

    ``frame.t_s`` is taken as seconds since vehicle boot. At most 255 detections per frame.
    """
    pos = np.asarray(frame.positions_ne_m, dtype=float)
    covs = np.asarray(frame.covs_ne_m2, dtype=float)
    n = pos.shape[0]
    if pos.shape != (n, 2) or covs.shape != (n, 2, 2):
        raise ValueError(f"detections must be (n, 2) with covariances (n, 2, 2), got "
                         f"{pos.shape}, {covs.shape}")
    out = [encode_detection_frame(frame.t_s, frame_seq, n, frame.footprint_ne_m, camera_north_m,
                                  camera_east_m, camera_height_m, roll_rad, pitch_rad, yaw_rad)]
    for i in range(n):
        out.append(encode_detection(frame.t_s, frame_seq, i, pos[i], covs[i],
                                    1.0 if scores is None else scores[i]))
    return out


@dataclass(frozen=True, eq=False)
class AssembledFrame:
    """A DETECTION_FRAME with all of its DETECTIONs, ordered by index."""

    header: DetectionFrameHeader
    detections: tuple[DetectionReport, ...]
    t_s: float | None = None          # the header's time on the caller's clock, if it gave one

    def to_tracker_frame(self, t_s: float | None = None) -> Frame:
        """The ``guidance.models.Frame`` (t_s, positions (n, 2), covs (n, 2, 2), footprint (4, 2)).

        ``t_s``: the frame's time on the caller's clock (``VehicleClock``); default its boot
        time.
        """
        n = len(self.detections)
        pos = np.array([d.pos_ne_m for d in self.detections]).reshape(n, 2)
        covs = np.array([d.cov_ne_m2_matrix for d in self.detections]).reshape(n, 2, 2)
        return Frame(t_s=self.header.time_boot_s if t_s is None else t_s, positions_ne_m=pos,
                     covs_ne_m2=covs, footprint_ne_m=np.array(self.header.footprint_ne_m))


class FrameAssembler:
    """Joins a DETECTION_FRAME and its ``det_count`` DETECTIONs (arriving in any order).

    ``add`` returns an ``AssembledFrame`` when the last piece arrives, else None; the time
    given with its header (``add(header, t_s)``) comes with it and is dropped with it. A frame
    is its ``frame_seq`` and its stamp: a header with the seq of a real frame and another
    stamp waits apart from it. Headers that disagree on one frame (a real one and a false one
    claiming more detections) wait side by side, up to ``MAX_HEADERS``, and the first whose
    detections are all in completes it: an incomplete header never holds a real frame up.
    At most ``max_pending`` frames wait; the oldest incomplete one is dropped and counted (a
    lost DETECTION must not become "looked and saw nothing"). So whatever arrives, at most
    ``max_pending`` x (``MAX_HEADERS`` + 256) pieces wait and ``remember`` frames are
    remembered. Duplicates of a finished frame and detections with an index past det_count
    are counted and ignored.
    """

    MAX_HEADERS = 4

    def __init__(self, max_pending: int = 4, remember: int = 32):
        self.max_pending = max_pending
        # (seq, stamp) -> [[(header, t_s), ...], {index: detection}]
        self._pending: OrderedDict[tuple[int, float], list] = OrderedDict()
        self._done: OrderedDict[tuple[int, float], None] = OrderedDict()
        self._remember = remember
        self.completed = 0
        self.dropped_incomplete = 0
        self.duplicates = 0
        self.inconsistent = 0

    def snapshot(self) -> dict:
        return {"completed": self.completed, "dropped_incomplete": self.dropped_incomplete,
                "duplicates": self.duplicates}

    def add(self, item: DetectionFrameHeader | DetectionReport,
            t_s: float | None = None) -> AssembledFrame | None:
        key = (item.frame_seq, item.time_boot_s)
        if key in self._done:
            self.duplicates += 1
            return None
        slot = self._pending.get(key)
        if slot is None:
            slot = self._pending[key] = [[], {}]
            while len(self._pending) > self.max_pending:
                self._pending.popitem(last=False)
                self.dropped_incomplete += 1
        headers, dets = slot
        if isinstance(item, DetectionFrameHeader):
            if any(h.det_count == item.det_count for h, _ in headers):
                self.duplicates += 1
                return None
            if len(headers) >= self.MAX_HEADERS:
                self.inconsistent += 1
                return None
            headers.append((item, t_s))
        else:
            if item.index in dets:
                self.duplicates += 1
                return None
            dets[item.index] = item
        for header, t_header in headers:
            n = header.det_count
            if all(i in dets for i in range(n)):
                del self._pending[key]
                self._done[key] = None
                while len(self._done) > self._remember:
                    self._done.popitem(last=False)
                self.completed += 1
                self.inconsistent += sum(1 for k in dets if k >= n)
                return AssembledFrame(header, tuple(dets[i] for i in range(n)), t_header)
        return None
