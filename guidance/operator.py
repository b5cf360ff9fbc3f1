"""For the operator: what the daemon tells a ground station and takes from it (issue 13). Pure:
vehicle seconds, the tracker's state and decoded commands in, decisions and messages out; the
daemon (``guidance.daemon_operator``) sends them.

- ``TrackWatch``, the lost rule per track (the ``lost`` section): a track is lost after
  ``lost.after_s`` without a detection (counted from the mission's start, or from its ROI, if
  it was never detected), or once detected when its position sigma, sqrt(trace P_pos), grows
  over ``lost.sigma_m``; it is reacquired by its next detection. ``check`` returns each
  change once. When every track is lost, ``lost.action`` says what the vehicle does.
- ``MapPublisher``: CAMERA_TRACKING_GEO_STATUS for the primary track (the most recently
  detected track that is not lost; track 1 before any detection) and ADSB_VEHICLE for every
  track (``bridge.map_messages`` says why that message), at the ``publish`` rates.
- ``roi_track``: where a ROI puts a track. Rule: the daemon tracks the configuration's
  number of targets, so a ROI *replaces* a track: the one whose gate (the tracker's, on its
  position covariance) holds the ROI, the nearest in its own sigmas if several do; if none
  does, the most uncertain track (largest sigma) is moved there. A ROI in no gate is a target
  the daemon was not tracking, and the most uncertain track is the one it knows least about.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bridge import fields
from bridge.map_messages import (
    TRACKING_ACTIVE,
    TRACKING_ERROR,
    TrackFix,
    encode_track_adsb,
    encode_tracking_geo_status,
)

LOST, REACQUIRED = "lost", "reacquired"


def position_sigma_m(cov: np.ndarray) -> float:
    """sqrt(trace) of a track's position covariance: its RMS radial error."""
    return math.sqrt(max(float(cov[0, 0] + cov[1, 1]), 0.0))


class TrackWatch:
    """The lost rule over ``n`` tracks from vehicle time ``t0_s``."""

    def __init__(self, lost_cfg, n: int, t0_s: float):
        self.after_s, self.sigma_m = lost_cfg.after_s, lost_cfg.sigma_m
        self.since_s = [t0_s] * n              # counting from here while never detected
        self.detected_s: list[float | None] = [None] * n
        self.lost = [False] * n
        self._counts = [0] * n                 # the tracker's detections so far

    @property
    def all_lost(self) -> bool:
        return all(self.lost)

    def on_counts(self, t_s: float, detections_per_track: list[int]) -> None:
        """The tracker's detection counts after a frame at ``t_s``: a count that went up is a
        detection of that track."""
        for i, (now, before) in enumerate(zip(detections_per_track, self._counts, strict=True)):
            if now > before:
                self.detected_s[i] = t_s
        self._counts = list(detections_per_track)

    def restart(self, i: int, t_s: float) -> None:
        """Track ``i`` was set anew (a ROI): never detected, counting from ``t_s``."""
        self.detected_s[i] = None
        self.since_s[i] = t_s

    def since_detection_s(self, i: int, now_s: float) -> float:
        d = self.detected_s[i]
        return math.inf if d is None else now_s - d

    def check(self, now_s: float, covs: np.ndarray) -> list[tuple[int, str]]:
        """(track, LOST or REACQUIRED) for each track whose state changed at ``now_s``."""
        changes = []
        for i, cov in enumerate(covs):
            d = self.detected_s[i]
            quiet = now_s - (self.since_s[i] if d is None else d) >= self.after_s
            lost = quiet or (d is not None and position_sigma_m(cov) > self.sigma_m)
            if lost != self.lost[i]:
                self.lost[i] = lost
                changes.append((i, LOST if lost else REACQUIRED))
        return changes

    def primary(self) -> int:
        """The most recently detected track that is not lost (else the most recently
        detected; the lower index on a tie); track 0 before any detection."""
        seen = [i for i, d in enumerate(self.detected_s) if d is not None]
        if not seen:
            return 0
        kept = [i for i in seen if not self.lost[i]] or seen
        return max(kept, key=lambda i: (self.detected_s[i], -i))


def track_fixes(means: np.ndarray, covs: np.ndarray, origin: fields.GeoOrigin,
                camera_ned_m: tuple[float, float, float] | None, watch: TrackWatch,
                now_s: float) -> list[TrackFix]:
    """Each track as a ground station is told it: geodetic on the ground (the origin's
    altitude: the model's flat ground), its sigmas, and its distance from the camera."""
    out = []
    for i, (m, c) in enumerate(zip(means, covs, strict=True)):
        lat, lon, alt = origin.to_geodetic(float(m[0]), float(m[1]), 0.0)
        dist = math.nan if camera_ned_m is None else math.dist(
            (float(m[0]), float(m[1]), 0.0), camera_ned_m)
        out.append(TrackFix(lat, lon, alt, position_sigma_m(c), float(m[2]), float(m[3]),
                            math.sqrt(max(float(c[2, 2] + c[3, 3]), 0.0)),
                            0.0 if math.isnan(dist) else dist,
                            watch.since_detection_s(i, now_s)))
    return out


@dataclass
class MapPublisher:
    """The map messages due at a vehicle time, each stream on its own period."""

    geo_status_hz: float
    tracks_hz: float
    _next_geo_s: float = -math.inf
    _next_tracks_s: float = -math.inf

    @classmethod
    def from_config(cls, publish_cfg, profile: str = "ardupilot") -> MapPublisher:
        """The ``publish`` rates; no ADSB_VEHICLE to PX4 unless ``adsb_on_px4`` (its traffic
        check takes the tracks for aircraft)."""
        on = publish_cfg.enabled
        tracks = on and (profile != "px4" or publish_cfg.adsb_on_px4)
        return cls(publish_cfg.geo_status_hz if on else 0.0,
                   publish_cfg.tracks_hz if tracks else 0.0)

    def due(self, now_s: float) -> tuple[bool, bool]:
        """(geo status due, tracks due) at ``now_s``; each due one is scheduled on."""
        geo = self.geo_status_hz > 0.0 and now_s >= self._next_geo_s
        if geo:
            self._next_geo_s = max(self._next_geo_s + 1.0 / self.geo_status_hz, now_s)
        tracks = self.tracks_hz > 0.0 and now_s >= self._next_tracks_s
        if tracks:
            self._next_tracks_s = max(self._next_tracks_s + 1.0 / self.tracks_hz, now_s)
        return geo, tracks

    @staticmethod
    def messages(fixes: list[TrackFix], watch: TrackWatch, geo: bool, tracks: bool,
                 tracking: bool = True) -> list:
        """CAMERA_TRACKING_GEO_STATUS (status ACTIVE, ERROR when lost, IDLE when not
        ``tracking``: a ROI NONE) and the ADSB_VEHICLE of each track."""
        out = []
        if geo and fixes:
            p = watch.primary()
            status = TRACKING_ERROR if watch.lost[p] else TRACKING_ACTIVE
            out.append(encode_tracking_geo_status(fixes[p], status if tracking else 0))
        if tracks:
            out.extend(encode_track_adsb(i, f, watch.lost[i]) for i, f in enumerate(fixes))
        return out


def roi_track(means: np.ndarray, covs: np.ndarray, north_m: float, east_m: float,
              gate_d2: float) -> int:
    """The track a ROI at (north, east) replaces (the module's rule)."""
    d2 = []
    for m, c in zip(means, covs, strict=True):
        r = np.array([north_m - m[0], east_m - m[1]])
        try:
            d2.append(float(r @ np.linalg.solve(c[:2, :2], r)))
        except np.linalg.LinAlgError:
            d2.append(math.inf)                  # a degenerate track holds no ROI
    inside = [i for i, d in enumerate(d2) if d <= gate_d2]
    if inside:
        return min(inside, key=lambda i: d2[i])
    return int(np.argmax([position_sigma_m(c) for c in covs]))


def roi_belief(north_m: float, east_m: float, sigma_m: float, vel_var_m2_s2: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """The track a ROI starts: at the ROI, velocity 0; position sd ``sigma_m`` (each axis),
    velocity variance the scenario's."""
    mean = np.array([north_m, east_m, 0.0, 0.0])
    cov = np.diag([sigma_m**2, sigma_m**2, vel_var_m2_s2, vel_var_m2_s2])
    return mean, cov
