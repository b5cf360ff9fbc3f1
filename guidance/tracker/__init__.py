"""Kalman/JPDA tracking of a known number of ground targets from unlabeled detections."""

from guidance.tracker.tracker import Frame, Tracker

__all__ = ["Frame", "Tracker"]
