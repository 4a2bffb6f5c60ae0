"""The operator's velocity stick: the teleop command (vx, vy [m/s], yaw rate [rad/s], base heading frame) that walks
the robot from its pose to a goal pose, as a person with a joystick closing the loop by eye would. One law for the
running system's `walk_to` (on /cmd_vel, closed on /odom) and the in-process drives (`roloma_sim.drive`).

Poses are (x [m], y [m], yaw [rad]) in the world. Far from the goal (beyond `face_beyond` [m]) the operator turns to
face it and walks forward (no sideways steps on a ramp); near it, it steps to the position and turns to the goal's
heading. Each component is proportional to its error (`gains`: position [1/s], heading [1/s]) and clipped (`limits`).
"""
from __future__ import annotations

import math

import numpy as np

DEFAULT_GAINS = (1.5, 1.5)             # [1/s] position, heading
DEFAULT_LIMITS = (0.2, 0.12, 0.4)      # [m/s, m/s, rad/s] vx, vy, yaw rate


def stick_command(pose, goal, gains=DEFAULT_GAINS, limits=DEFAULT_LIMITS,
                  face_beyond: float | None = None) -> tuple[float, float, float]:
    """(vx, vy, yaw rate) towards `goal` from `pose`; with face_beyond, farther than that the heading goal is the
    direction of the goal (and the robot walks forward only once it roughly faces it)."""
    px, py, pyaw = (float(v) for v in pose)
    gx, gy, gyaw = (float(v) for v in goal)
    c, s = math.cos(pyaw), math.sin(pyaw)
    ex, ey = c * (gx - px) + s * (gy - py), -s * (gx - px) + c * (gy - py)       # position error, heading frame
    far = face_beyond is not None and math.hypot(ex, ey) > face_beyond
    e_yaw = math.remainder((math.atan2(gy - py, gx - px) if far else gyaw) - pyaw, 2.0 * math.pi)
    if far:
        ey = 0.0
        ex = ex * max(0.0, math.cos(e_yaw)) ** 4            # turn towards it (in place) first, then walk
    return (float(np.clip(gains[0] * ex, -limits[0], limits[0])), float(np.clip(gains[0] * ey, -limits[1], limits[1])),
            float(np.clip(gains[1] * e_yaw, -limits[2], limits[2])))


def pose_error(pose, goal) -> tuple[float, float]:
    """(distance [m], |heading error| [rad]) of `pose` from `goal`."""
    return (math.hypot(float(goal[0]) - float(pose[0]), float(goal[1]) - float(pose[1])),
            abs(math.remainder(float(goal[2]) - float(pose[2]), 2.0 * math.pi)))
