"""The paper's models, one copy each, shared by the simulator, the tracker and the planner.

Every function here is a scalar ``numba.njit`` kernel: the planner calls them inside its
batched cost loop, the simulator and the tracker call them from Python. Frame: local NED in
metres, heading clockwise from north, positive bank = right wing down.
"""

from guidance.models.camera import (
    CameraGeometry,
    footprint_corners_ned_m,
    in_fov,
    points_in_quad,
)
from guidance.models.fuel import FuelTable, energy_wh, power_w
from guidance.models.kinematics import cv_process_noise, cv_transition, uav_step
from guidance.models.measurement import measurement_cov

__all__ = [
    "CameraGeometry",
    "FuelTable",
    "cv_process_noise",
    "cv_transition",
    "energy_wh",
    "footprint_corners_ned_m",
    "in_fov",
    "measurement_cov",
    "points_in_quad",
    "power_w",
    "uav_step",
]
