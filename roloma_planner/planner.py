"""High-level planning API: task name + start state (+ target) -> trajectory. No ROS.

    from roloma_planner.planner import plan
    result = plan("turn_wheel", q_start=robot.q_standing)
    result.trajectory.save("wheel.npz")
"""
from __future__ import annotations

import numpy as np

from .robot import RobotDescription, load_robot
from .tasks import get_task
from .transcription import SolveResult, print_progress, solve
from .types import Pose


def plan(task: str, q_start: np.ndarray | None = None, target: Pose | None = None,
         params: dict | None = None, objective: str = "baseline", robot: RobotDescription | None = None,
         solver: str | None = None, solver_options: dict | None = None, progress=print_progress,
         guess=None) -> SolveResult:
    """Plan `task` from the configuration `q_start` (25, Pinocchio; default: standing).

    objective: "baseline" (NLP 1, min torque/force), "none" (NLP 1, feasibility) or "robust" (NLP 3).
    Raises PlanningError (ValueError) for a request that cannot be posed (unknown task, bad parameter,
    unreachable target); a solver failure is returned as `success=False` with the last iterate.
    """
    robot = robot or load_robot()
    q_start = robot.q_standing if q_start is None else np.asarray(q_start, dtype=float)
    t = get_task(task)
    if objective == "robust":
        from .transcription import PlanningError
        raise PlanningError("objective 'robust' (NLP 3) is not available yet")
    problem = t.problem(robot, q_start, target, params, objective)
    return solve(problem, guess=guess, solver=solver, options=solver_options, progress=progress)
