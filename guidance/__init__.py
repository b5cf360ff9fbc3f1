"""Fuel-efficient moving-target tracking guidance for small fixed-wing UAVs.

The pure core lives here: ``guidance.models`` (the physics, one copy), ``guidance.tracker``
(Kalman/JPDA), ``guidance.planner`` (NBO) and ``guidance.mission`` (the in-process closed
loop). Nothing in the core opens a socket, reads a wall clock or touches global random state.
"""

__version__ = "0.1.0"
