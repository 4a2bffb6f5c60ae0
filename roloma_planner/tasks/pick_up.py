"""pick_up: the gripper reaches down to an object lying on the floor, grasps its handle and lifts it straight up,
the four feet on the ground (the paper's Fig. 5a; its leg-fault analysis in `roloma reproduce`)."""
from __future__ import annotations

import numpy as np

from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.transcription import PlanningError, Problem
from roloma_planner.tasks.base import Task, TaskContext, grasp_knot_targets, knot_acceleration
from roloma_planner.model.geometry import heading_rotation


def carried_load(robot: RobotDescription, pb: Problem, mass: float) -> np.ndarray:
    """The held object's force on the gripper per interval (N, 3) [N, world]: m (g - p̈) along the planned handle
    path p from the grasp (the first path knot) on, its weight plus what accelerates it; 0 before the grasp."""
    k0, handle = grasp_knot_targets(pb)
    acc = knot_acceleration(handle, pb.h)
    g = np.asarray(robot.model.gravity.linear, dtype=float)            # [m/s^2, world], (0, 0, -9.81)
    load = np.zeros((pb.n_intervals, 3))
    load[k0:] = float(mass) * (g - acc[:pb.n_intervals - k0])
    return load


class PickUp(Task):
    name = "pick_up"

    def execution(self, params: dict):
        """Grasp the handle at the end of the reach phase; the object rises by lift_height (at least 90 %, measured
        while the grasp holds)."""
        from roloma_planner.execution import ExecutionSpec

        return ExecutionSpec(prop="object", grasp=True, grasp_at_s=float(params["reach_time"]),
                             lift_body="object", expected_lift_m=float(params["lift_height"]), min_lift_ratio=0.9)

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        if not 0.0 < float(params["lift_height"]) <= 0.8:
            raise PlanningError(f"lift_height {params['lift_height']} m outside 0..0.8 m")
        if not 0.0 <= float(params["object_mass"]) <= 20.0:
            raise PlanningError(f"object_mass {params['object_mass']} kg outside 0..20 kg")
        a = np.asarray(params["approach_in_base"], dtype=float)
        if a.shape != (3,) or not np.linalg.norm(a) > 0:
            raise PlanningError("approach_in_base must be a non-zero 3-vector")

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """Handle positions [m, world]: the grasp point raised by s · lift_height."""
        up = np.array([0.0, 0.0, float(ctx.params["lift_height"])])
        return ctx.target.translation + np.asarray(s)[:, None] * up

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """The gripper's approach axis [world]: approach_in_base turned by the start heading."""
        d = heading_rotation(ctx.q_start) @ np.asarray(ctx.params["approach_in_base"], dtype=float)
        return np.tile(d / np.linalg.norm(d), (len(s), 1))

    def refine(self, pb: Problem, ctx: TaskContext) -> Problem:
        pb.ee_load = carried_load(ctx.robot, pb, float(pb.task_params["object_mass"]))
        return pb
