"""reach_point: the gripper reaches a point and holds it (Sec. 5 of the paper)."""
from __future__ import annotations

import numpy as np

from roloma_planner.tasks.base import Task, TaskContext


class ReachPoint(Task):
    name = "reach_point"

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """The target point [m, world] at every knot of the task phase."""
        return np.tile(ctx.target.translation, (len(s), 1))

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray | None:
        return None
