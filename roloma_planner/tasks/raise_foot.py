"""raise_foot: one foot breaks contact for part of the motion while the gripper holds a point
(paper Sec. 4.5, Fig. 6 — making and breaking contacts with NLP 1 and NLP 3)."""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.transcription import PlanningError, Problem
from roloma_planner.tasks.base import Task, TaskContext


def _seconds_to_interval(t: float, duration: float, n: int) -> int:
    return int(round(float(t) / duration * n))


class RaiseFoot(Task):
    name = "raise_foot"
    nullable_params = ("target_in_base",)    # null: hold the gripper where it is at the start

    def default_target(self, robot: RobotDescription, q_start: np.ndarray, params: dict) -> pin.SE3:
        if params.get("target_in_base") is None:          # hold where the gripper is at the start
            return robot.frame_placement(q_start, robot.ee_frame)
        return super().default_target(robot, q_start, params)

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        if params["swing_foot"] not in ("LF", "LH", "RF", "RH"):
            raise PlanningError(f"swing_foot must be one of LF, LH, RF, RH, not {params['swing_foot']!r}")
        t0, t1, dur = float(params["swing_start"]), float(params["swing_end"]), float(params["duration"])
        if not (0.0 < t0 < t1 < dur) or not (math.isfinite(t0) and math.isfinite(t1)):
            raise PlanningError(f"swing [{t0}, {t1}] s must lie strictly inside the motion (0, {dur}) s")
        if float(params["swing_clearance"]) < 0.0:
            raise PlanningError("swing_clearance must be >= 0")

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        return np.tile(ctx.target.translation, (len(s), 1))

    def approach(self, ctx: TaskContext, s: np.ndarray):
        return None

    def refine(self, pb: Problem, ctx: TaskContext) -> Problem:
        p = pb.task_params
        N = pb.n_intervals
        k0 = _seconds_to_interval(p["swing_start"], pb.duration, N)
        k1 = _seconds_to_interval(p["swing_end"], pb.duration, N)
        if not 0 < k0 < k1 < N:
            raise PlanningError(f"swing [{p['swing_start']}, {p['swing_end']}] s is shorter than one interval "
                                f"at {pb.rate_hz} Hz or touches the ends of the motion")
        foot = ctx.robot.legs.index(p["swing_foot"])
        pb.schedule = pb.schedule.with_swing(foot, k0, k1)
        pb.swing_clearance = float(p["swing_clearance"])
        pb.task_params = dict(p, swing_intervals=[k0, k1], swing_foot_index=foot)
        return pb
