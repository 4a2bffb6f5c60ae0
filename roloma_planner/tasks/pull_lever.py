"""pull_lever: the gripper pulls a lever handle along its arc from the rest to the final angle."""
from __future__ import annotations

import math

import numpy as np

from roloma_planner.tasks.base import Task, TaskContext


class PullLever(Task):
    name = "pull_lever"
    approach_mode = "perpendicular"     # the gripper closes around the handle bar (along the hinge axis)

    def execution(self, params: dict):
        """Grasp the lever at the end of the reach phase; the plan turns its hinge by this much [rad]."""
        from roloma_planner.execution import ExecutionSpec

        return ExecutionSpec(prop="lever", prop_joint="lever_hinge", grasp=True,
                             grasp_at_s=float(params["reach_time"]),
                             expected_prop_motion_rad=math.radians(float(params["final_angle_deg"]) - float(params["rest_angle_deg"])))

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        from roloma_planner.nlp.transcription import PlanningError
        if not 0.05 <= float(params["length"]) <= 1.5:
            raise PlanningError(f"lever length {params['length']} m outside 0.05..1.5 m")

    def _angle(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        p = ctx.params
        a0, a1 = math.radians(p["rest_angle_deg"]), math.radians(p["final_angle_deg"])
        return a0 + (a1 - a0) * s

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """Handle positions [m, world]: c + L (cos φ x_l + sin φ y_l)."""
        ph = self._angle(ctx, s)
        R, c, L = ctx.target.rotation, ctx.target.translation, float(ctx.params["length"])
        return c + L * (np.cos(ph)[:, None] * R[:, 0] + np.sin(ph)[:, None] * R[:, 1])

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """The hinge axis: the gripper's approach axis stays perpendicular to it (grasp around the bar)."""
        return np.tile(ctx.target.rotation[:, 2], (len(s), 1))
