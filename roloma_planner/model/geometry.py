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


def planar_yaw(R: np.ndarray) -> float:
    """[rad] the angle of the z-rotation closest to R (from its xy block): defined also for frames whose x axis is
    vertical (a wheel's target), and a yaw of the whole scene adds to it."""
    return math.atan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])


def quaternion_yaw(x: float, y: float, z: float, w: float) -> float:
    """[rad] heading of the rotation of the quaternion (x, y, z, w): `yaw_of` its rotation matrix."""
    n = x * x + y * y + z * z + w * w
    return math.atan2(2 * (x * y + z * w) / n, 1 - 2 * (y * y + z * z) / n)


def heading_rotation(q: np.ndarray) -> np.ndarray:
    """3x3 rotation about world z by the heading (yaw) of the base of configuration q (Pinocchio q)."""
    return rot_z(quaternion_yaw(*(float(c) for c in q[3:7])))
