"""A mission file (config/missions/*.yaml): a sequence of legs an operator runs on the running system, walking
between stations with the velocity stick and asking for tasks where the robot stands (`roloma mission`).

One schema (`Mission`), the YAML holding the values. Poses are [x m, y m, heading deg] in the world.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from roloma_planner.schema import ConfigError, load_typed


@dataclass(frozen=True)
class Leg:
    """A walk (waypoints) or a task (its name, with an objective and a rate if given)."""

    name: str
    walk: list[list[float]] | None = None     # waypoints [x m, y m, heading deg]
    facing: bool | None = None                # walk facing the way (default true); false: as the stick points
    task: str | None = None
    objective: str | None = None              # baseline (default) | robust | none
    rate_hz: float | None = None              # [Hz] the task's transcription rate (default: the task's)

    def check(self) -> str:
        from roloma_planner.tasks import TASKS

        if (self.walk is None) == (self.task is None):
            return f"leg '{self.name}': give either walk (waypoints) or task"
        if self.walk is not None:
            if not self.walk or any(len(w) != 3 for w in self.walk):
                return f"leg '{self.name}': walk is a list of [x, y, heading_deg] waypoints"
        elif self.task not in TASKS:
            return f"leg '{self.name}': unknown task '{self.task}' (available: {', '.join(sorted(TASKS))})"
        if self.objective not in (None, "baseline", "robust", "none"):
            return f"leg '{self.name}': objective must be baseline, robust or none"
        if self.rate_hz is not None and not 5.0 <= self.rate_hz <= 1000.0:
            return f"leg '{self.name}': rate_hz {self.rate_hz} outside 5..1000"
        return ""

    @property
    def kind(self) -> str:
        return "walk" if self.walk is not None else "task"


@dataclass(frozen=True)
class Mission:
    description: str
    start: list[float]                 # [x m, y m, heading deg]
    walk_limits: list[float]           # [m/s, m/s, rad/s]
    walk_tolerance: list[float]        # [m, deg]
    legs: list[Leg]

    def check(self) -> str:
        if len(self.start) != 3 or len(self.walk_limits) != 3 or len(self.walk_tolerance) != 2:
            return "start is [x, y, heading_deg], walk_limits [vx, vy, yaw_rate], walk_tolerance [m, deg]"
        if not self.legs:
            return "a mission needs at least one leg"
        if any(v <= 0 for v in self.walk_limits + self.walk_tolerance):
            return "walk_limits and walk_tolerance must be > 0"
        return ""


def load_mission(path: str | Path | None = None) -> Mission:
    """The mission in `path` (default config/missions/facility.yaml); ConfigError (a ValueError) naming what is
    wrong, FileNotFoundError if there is no such file."""
    import yaml

    from roloma_planner.config import config_dir

    p = Path(path) if path else config_dir() / "missions" / "facility.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"no mission file {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as e:
        raise ConfigError(f"{p}: not YAML: {str(e).splitlines()[0]}") from None
    return load_typed(Mission, data, str(p))
