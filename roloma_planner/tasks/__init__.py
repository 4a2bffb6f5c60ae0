"""Manipulation tasks as declarative definitions: `config/tasks/<name>.yaml` + one class each.

A task turns a target pose (or its default relative to the robot) and parameters into an NLP
`Problem`: duration, grid, contact schedule and end-effector targets. `get_task(name)` looks one up.
"""
from __future__ import annotations

from roloma_planner.nlp.transcription import PlanningError
from roloma_planner.tasks.base import Task, UnreachableTarget
from roloma_planner.tasks.pick_up import PickUp
from roloma_planner.tasks.pull_lever import PullLever
from roloma_planner.tasks.pull_rope import PullRope
from roloma_planner.tasks.push_gate import PushGate
from roloma_planner.tasks.raise_foot import RaiseFoot
from roloma_planner.tasks.reach_point import ReachPoint
from roloma_planner.tasks.turn_wheel import TurnWheel

TASKS: dict[str, type[Task]] = {"turn_wheel": TurnWheel, "pull_lever": PullLever, "reach_point": ReachPoint,
                                "raise_foot": RaiseFoot, "pull_rope": PullRope, "pick_up": PickUp, "push_gate": PushGate}


def get_task(name: str) -> Task:
    """The task called `name`; PlanningError listing the known ones otherwise."""
    try:
        return TASKS[name]()
    except KeyError:
        raise PlanningError(f"unknown task '{name}' (available: {', '.join(sorted(TASKS))})") from None


__all__ = ["Task", "TASKS", "get_task", "UnreachableTarget", "TurnWheel", "PullLever", "ReachPoint", "RaiseFoot",
           "PullRope", "PickUp", "PushGate"]
