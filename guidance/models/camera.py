"""The fixed, body-mounted, downward camera (paper IV-B).

The camera looks along the body z axis (down when wings are level); its image is
``FOV_w`` wide across the wings and ``FOV_h`` tall along the nose. A ground point is in view
when the vector from the camera to the point, rotated into the body frame with the UAV's roll,
pitch and yaw, points below the camera and both of its angles are inside the half-FOVs.
With the wings level the footprint is the paper's rectangle
``|along| <= z tan(FOV_h/2), |cross| <= z tan(FOV_w/2)``; a positive (right-wing-down) bank
swings the belly and so the footprint to the left, the outside of a right turn.

``footprint_corners_ned_m`` is the footprint at pitch 0 (the paper's model, compiled);
``footprint_corners_rpy`` at any roll, pitch and yaw (the camera node's frames, and the
daemon's check of every frame it is sent), the same function at pitch 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numba import njit


@dataclass(frozen=True)
class CameraGeometry:
    """Half-FOV tangents of a pin-hole camera from its focal plane and focal length."""

    tan_half_w: float  # across the wings (image width)
    tan_half_h: float  # along the nose (image height)

    @classmethod
    def from_sensor(cls, width_mm: float, height_mm: float, focal_mm: float) -> CameraGeometry:
        # FOV_w = 2 atan(x_sens / 2 f): tan(FOV_w / 2) = x_sens / 2 f
        return cls(tan_half_w=width_mm / (2.0 * focal_mm), tan_half_h=height_mm / (2.0 * focal_mm))

    @property
    def fov_w_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.tan_half_w))

    @property
    def fov_h_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.tan_half_h))


@njit(cache=True)
def in_fov(d_north_m, d_east_m, d_down_m, roll_rad, pitch_rad, yaw_rad, tan_half_w, tan_half_h):
    """Exact projective visibility of a point ``d`` (NED, camera to point) from the body camera.

    Body vector ``b = Rx(roll) Ry(pitch) Rz(yaw) d`` (NED to body, aerospace 3-2-1).
    Visible iff ``b_z > 0`` (below the camera), ``|b_x| <= b_z tan(FOV_h/2)`` and
    ``|b_y| <= b_z tan(FOV_w/2)``.
    """
    return in_fov_cs(d_north_m, d_east_m, d_down_m, math.cos(roll_rad), math.sin(roll_rad),
                     math.cos(pitch_rad), math.sin(pitch_rad), math.cos(yaw_rad),
                     math.sin(yaw_rad), tan_half_w, tan_half_h)


@njit(cache=True)
def in_fov_cs(d_north_m, d_east_m, d_down_m, cos_roll, sin_roll, cos_pitch, sin_pitch,
              cos_yaw, sin_yaw, tan_half_w, tan_half_h):
    """``in_fov`` with the attitude's cosines and sines given (the planner's hot loop reuses
    them for every point and target of a step)."""
    x1 = cos_yaw * d_north_m + sin_yaw * d_east_m        # along the heading
    y1 = -sin_yaw * d_north_m + cos_yaw * d_east_m       # across, to the right
    x2 = cos_pitch * x1 - sin_pitch * d_down_m           # pitch about body y
    z2 = sin_pitch * x1 + cos_pitch * d_down_m
    yb = cos_roll * y1 + sin_roll * z2                   # roll about body x
    zb = -sin_roll * y1 + cos_roll * z2
    if zb <= 0.0:
        return False
    return abs(x2) <= zb * tan_half_h and abs(yb) <= zb * tan_half_w


@njit(cache=True)
def footprint_corners_ned_m(north_m, east_m, altitude_m, roll_rad, yaw_rad,
                            tan_half_w, tan_half_h):
    """Ground footprint (4, 2) of the camera at pitch 0, corners in order (a convex quad).

    The frustum's four edge rays ``(+-tan_h, +-tan_w, 1)`` in the body frame are rotated to
    NED and cut with the ground plane. Order: front-right, front-left, back-left, back-right.
    Rays that do not reach the ground (bank past 90 deg minus half the FOV) make no footprint;
    the caller's bank limit keeps them out of reach.
    """
    out = np.empty((4, 2))
    sx = (1.0, 1.0, -1.0, -1.0)
    sw = (1.0, -1.0, -1.0, 1.0)
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    for i in range(4):
        bx = sx[i] * tan_half_h
        by = sw[i] * tan_half_w
        # body to level frame (inverse roll): y1 = cr by - sr bz, z1 = sr by + cr bz, bz = 1
        y1 = cr * by - sr
        z1 = sr * by + cr
        scale = altitude_m / z1
        along = bx * scale
        cross = y1 * scale
        out[i, 0] = north_m + cy * along - sy * cross
        out[i, 1] = east_m + sy * along + cy * cross
    return out


@njit(cache=True)
def points_in_quad(points_ne_m, corners_ne_m):
    """Inside test (n,) of ground points (n, 2) against a convex quad (4, 2), either winding."""
    n = points_ne_m.shape[0]
    out = np.empty(n, dtype=np.bool_)
    # orientation of the polygon from its signed area
    area = 0.0
    for i in range(4):
        j = (i + 1) % 4
        area += corners_ne_m[i, 0] * corners_ne_m[j, 1] - corners_ne_m[j, 0] * corners_ne_m[i, 1]
    sign = 1.0 if area > 0.0 else -1.0
    for k in range(n):
        px, py = points_ne_m[k, 0], points_ne_m[k, 1]
        inside = True
        for i in range(4):
            j = (i + 1) % 4
            ex = corners_ne_m[j, 0] - corners_ne_m[i, 0]
            ey = corners_ne_m[j, 1] - corners_ne_m[i, 1]
            cross = ex * (py - corners_ne_m[i, 1]) - ey * (px - corners_ne_m[i, 0])
            if sign * cross < -1e-9:
                inside = False
                break
        out[k] = inside
    return out


# A footprint corner ray must point at least this far below the horizon: past it the
# footprint runs towards the horizon and its far corners mean nothing.
MIN_RAY_DEPRESSION_RAD = math.radians(5.0)


class NoFootprint(ValueError):
    """A pose whose camera does not see a bounded patch of the ground plane."""


def body_ray_to_ned(bx: float, by: float, bz: float, roll_rad: float, pitch_rad: float,
                    yaw_rad: float) -> tuple[float, float, float]:
    """A body-frame vector in NED: ``d = Rz(yaw)' Ry(pitch)' Rx(roll)' b``.

    The exact inverse of the rotation in ``in_fov_cs`` (NED to body,
    ``b = Rx(roll) Ry(pitch) Rz(yaw) d``), undone step by step in reverse order.
    """
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    y2 = cr * by - sr * bz                  # undo roll about body x
    z2 = sr * by + cr * bz
    x1 = cp * bx + sp * z2                  # undo pitch about body y
    z1 = -sp * bx + cp * z2
    d_n = cy * x1 - sy * y2                 # undo yaw about down
    d_e = sy * x1 + cy * y2
    return d_n, d_e, z1


def footprint_corners_rpy(north_m: float, east_m: float, height_m: float, roll_rad: float,
                          pitch_rad: float, yaw_rad: float, tan_half_w: float,
                          tan_half_h: float) -> np.ndarray:
    """Ground footprint (4, 2) [north, east] of the body camera at any attitude.

    Corner rays ``b = (+-tan_h, +-tan_w, 1)`` (front-right, front-left, back-left,
    back-right, the order of ``footprint_corners_ned_m``) rotated to NED, ``d``, and cut with
    the ground: ``corner = camera + (height / d_down) (d_n, d_e)``. A convex quad whenever
    every corner ray reaches the ground (a projective image of the image rectangle). Raises
    ``NoFootprint`` if a corner ray points less than ``MIN_RAY_DEPRESSION_RAD`` below the
    horizon, or the height is not positive.
    """
    if not height_m > 0.0:
        raise NoFootprint(f"camera height {height_m:g} m is not above the ground")
    rays = _corner_rays_ned(tan_half_w, tan_half_h, roll_rad, pitch_rad, yaw_rad)
    if pitch_rad == 0.0:        # the shared model, bit for bit the bundled sim's footprint
        return footprint_corners_ned_m(north_m, east_m, height_m, roll_rad, yaw_rad,
                                       tan_half_w, tan_half_h)
    out = np.empty((4, 2))
    for i, (d_n, d_e, d_d) in enumerate(rays):
        scale = height_m / d_d                      # ray parameter where down = height
        out[i, 0] = north_m + scale * d_n
        out[i, 1] = east_m + scale * d_e
    return out


def _corner_rays_ned(tan_half_w, tan_half_h, roll_rad, pitch_rad, yaw_rad) -> list:
    """The four corner rays in NED; ``NoFootprint`` if one is too close to the horizon."""
    rays = []
    for i, (sx, sw) in enumerate(((1, 1), (1, -1), (-1, -1), (-1, 1))):
        d = body_ray_to_ned(sx * tan_half_h, sw * tan_half_w, 1.0, roll_rad, pitch_rad, yaw_rad)
        # depression below the horizon: d_down / |d| > sin(min)
        if d[2] <= math.sin(MIN_RAY_DEPRESSION_RAD) * math.sqrt(d[0]**2 + d[1]**2 + d[2]**2):
            raise NoFootprint(f"corner ray {i} does not reach the ground (roll "
                              f"{math.degrees(roll_rad):.1f}, pitch "
                              f"{math.degrees(pitch_rad):.1f} deg)")
        rays.append(d)
    return rays
