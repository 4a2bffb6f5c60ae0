"""turn_wheel: the gripper turns a hand wheel clockwise (seen from the robot) on its rim."""
from __future__ import annotations

import math

import numpy as np

from roloma_planner.tasks.base import Task, TaskContext


class TurnWheel(Task):
    name = "turn_wheel"

    def execution(self, params: dict):
        """Grasp the wheel at the end of the reach phase; the plan turns its hinge by this much [rad]."""
        from roloma_planner.execution import ExecutionSpec

        return ExecutionSpec(prop="wheel", prop_joint="wheel_hinge", grasp=True,
                             grasp_at_s=float(params["reach_time"]),
                             expected_prop_motion_rad=-2 * math.pi * float(params["revolutions"]),
                             min_prop_motion_ratio=330.0 / 360.0)   # the gripper slips a little on the rim

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        from roloma_planner.nlp.transcription import PlanningError
        if not 0.02 <= float(params["radius"]) <= 1.0:
            raise PlanningError(f"wheel radius {params['radius']} m outside 0.02..1 m")

    def _angle(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        p = ctx.params
        return math.radians(p["start_angle_deg"]) - 2 * math.pi * float(p["revolutions"]) * s

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """Rim points [m, world] at phase s: c + r (cos θ x_w + sin θ y_w), θ decreasing."""
        th = self._angle(ctx, s)
        R, c, r = ctx.target.rotation, ctx.target.translation, float(ctx.params["radius"])
        return c + r * (np.cos(th)[:, None] * R[:, 0] + np.sin(th)[:, None] * R[:, 1])

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """The gripper points into the wheel: along −z_w."""
        return np.tile(-ctx.target.rotation[:, 2], (len(s), 1))
