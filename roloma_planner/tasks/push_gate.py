"""push_gate: the gripper takes a gate's knob and pushes the gate open around its vertical hinge, away from the
robot, standing wherever the robot stands (the ramp below the gate, paper Sec. 4.1)."""
from __future__ import annotations

import math

import numpy as np

from roloma_planner.nlp.transcription import PlanningError
from roloma_planner.tasks.base import Task, TaskContext


class PushGate(Task):
    name = "push_gate"

    def execution(self, params: dict):
        """Grasp the knob at the end of the reach phase; the plan turns the hinge by open_angle_deg, done when the
        gate opened at least min_open_angle_deg."""
        from roloma_planner.execution import ExecutionSpec

        planned = math.radians(float(params["open_angle_deg"]))
        return ExecutionSpec(prop="gate", prop_joint="gate_hinge", grasp=True,
                             grasp_at_s=float(params["reach_time"]), expected_prop_motion_rad=planned,
                             min_prop_motion_ratio=float(params["min_open_angle_deg"]) / float(params["open_angle_deg"]))

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        a, a_min = float(params["open_angle_deg"]), float(params["min_open_angle_deg"])
        if not 0.0 < a <= 95.0:
            raise PlanningError(f"open_angle_deg {a} outside 0..95 deg")
        if not 0.0 < a_min <= a:
            raise PlanningError(f"min_open_angle_deg {a_min} must be in 0..open_angle_deg ({a})")
        if not 0.1 <= float(params["knob_distance"]) <= 1.0 or not 0.0 <= float(params["knob_offset"]) <= 0.15:
            raise PlanningError("knob_distance must be 0.1..1 m and knob_offset 0..0.15 m")

    def _angle(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        return math.radians(float(ctx.params["open_angle_deg"])) * np.asarray(s)

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """Knob positions [m, world] at phase s: the closed knob (-knob_offset, -knob_distance, 0) of the gate frame
        turned by φ(s) = s · open_angle about the hinge axis (its z)."""
        phi = self._angle(ctx, s)
        d, off = float(ctx.params["knob_distance"]), float(ctx.params["knob_offset"])
        local = np.column_stack([-off * np.cos(phi) + d * np.sin(phi), -off * np.sin(phi) - d * np.cos(phi),
                                 np.zeros_like(phi)])
        return ctx.target.translation + local @ ctx.target.rotation.T

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """The panel's normal away from the robot [world]: the gripper pushes into the panel."""
        phi = self._angle(ctx, s)
        local = np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)])
        return local @ ctx.target.rotation.T
