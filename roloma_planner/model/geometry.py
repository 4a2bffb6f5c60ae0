"""Small rotation helpers shared by the planner's tasks and the robot's control loop (numpy only).

Frames: R is a 3x3 rotation matrix (body -> world); yaw is the rotation about world z [rad].
"""
from __future__ import annotations

import math

import numpy as np


def yaw_of(R: np.ndarray) -> float:
    """[rad] heading of the rotation R: the angle of its x axis projected on the world xy plane."""
    return math.atan2(R[1, 0], R[0, 0])


def rot_z(yaw: float) -> np.ndarray:
    """3x3 rotation about world z by `yaw` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def heading_rotation(q: np.ndarray) -> np.ndarray:
    """3x3 rotation about world z by the heading (yaw) of the base of configuration q (Pinocchio q)."""
    x, y, z, w = (float(c) for c in q[3:7])
    n = x * x + y * y + z * z + w * w
    # yaw of the base rotation matrix: atan2(R[1, 0], R[0, 0]) of the unit quaternion
    return rot_z(math.atan2(2 * (x * y + z * w) / n, 1 - 2 * (y * y + z * z) / n))
