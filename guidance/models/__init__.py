"""The paper's models, one copy each, shared by the simulator, the tracker and the planner.

The functions are scalar ``numba.njit`` kernels: the planner calls them inside its batched
cost loop, the simulator and the tracker call them from Python. Coordinates: local NED
in metres, heading clockwise from north, positive bank = right wing down. ``Frame`` (one camera
frame: detections and the footprint looked at) is the value the simulator and the bridge make
and the tracker takes.

With ``guidance.config`` this package is the bottom of the import graph: it imports nothing
else of the project, and everything may import it (``tests/test_import_direction.py``).
"""

from guidance.models import jit_cache

jit_cache.refresh()                     # before anything is compiled: caches of changed sources go

from guidance.models.camera import (
    CameraGeometry,
    footprint_corners_ned_m,
    in_fov,
    points_in_quad,
)
from guidance.models.frame import Frame, frame_problem
from guidance.models.fuel import FuelTable, energy_wh, power_w
from guidance.models.kinematics import cv_process_noise, cv_transition, uav_step
from guidance.models.measurement import measurement_cov

__all__ = [
    "CameraGeometry",
    "Frame",
    "FuelTable",
    "cv_process_noise",
    "cv_transition",
    "energy_wh",
    "footprint_corners_ned_m",
    "frame_problem",
    "in_fov",
    "measurement_cov",
    "points_in_quad",
    "power_w",
    "uav_step",
]
