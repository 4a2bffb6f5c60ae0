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
