"""What a caller sends the planner and gets back: task requests, results, SUF profiles, poses.

No ROS here: `roloma_msgs_py.convert` maps these to and from `roloma_msgs` messages.
Units: m, s, Hz, N, N m, rad. Poses are in the world frame, quaternions are (x, y, z, w).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

OBJECTIVES = ("baseline", "robust", "none")


@dataclass
class Pose:
    """A rigid pose: position [m] and unit quaternion (x, y, z, w)."""

    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    quaternion: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    def __post_init__(self) -> None:
        self.position = np.asarray(self.position, dtype=float).reshape(3)
        self.quaternion = np.asarray(self.quaternion, dtype=float).reshape(4)

    def validate(self, tol: float = 1e-3) -> str | None:
        """None if valid, else a human-readable reason (NaN, non-unit quaternion)."""
        if not np.all(np.isfinite(self.position)):
            return "target position contains NaN or inf"
        if not np.all(np.isfinite(self.quaternion)):
            return "target orientation contains NaN or inf"
        n = float(np.linalg.norm(self.quaternion))
        if abs(n - 1.0) > tol:
            return f"target quaternion is not unit length (|q| = {n:.4g})"
        return None


@dataclass
class TaskRequest:
    """What an operator asks for: plan (and maybe execute) `task` at `target`."""

    task: str = ""
    target: Pose | None = None          # None: use the latest motion-capture pose
    duration: float = 0.0               # [s], <= 0: the task's default
    rate_hz: float = 0.0                # [Hz], <= 0: the default
    objective: str = "baseline"         # one of OBJECTIVES
    execute: bool = False
    params: dict = field(default_factory=dict)

    def validate(self) -> str | None:
        """None if the request is well formed, else the reason (checked before any solve)."""
        if self.target is not None:
            reason = self.target.validate()
            if reason:
                return reason
        from roloma_planner.validation import LIMITS

        for name in ("duration", "rate_hz"):
            if not math.isfinite(getattr(self, name)):
                return f"{name} is not finite"
        if self.duration > LIMITS["max_duration_s"]:
            return f"duration: {self.duration:g} s is longer than the {LIMITS['max_duration_s']:g} s one plan may last"
        if self.rate_hz > LIMITS["max_rate_hz"]:
            return f"rate_hz: {self.rate_hz:g} Hz is above {LIMITS['max_rate_hz']:g} Hz"
        if len(self.task) > LIMITS["max_name_chars"]:
            return f"task: a name of {len(self.task)} characters (at most {LIMITS['max_name_chars']})"
        if self.objective not in OBJECTIVES:
            return f"unknown objective '{self.objective}' (expected one of {', '.join(OBJECTIVES)})"
        return None


@dataclass
class TaskResult:
    """Outcome of a task request. `reason` is empty on success."""

    success: bool
    reason: str = ""
    trajectory_id: str = ""
    solve_time_s: float = 0.0
    iterations: int = 0
    suf_min: float = math.nan           # [N] the paper's SUF (a lower bound)
    suf_mean: float = math.nan          # [N]
    duration: float = 0.0               # [s]
    suf_exact_min: float = math.nan     # [N] the exact SUF
    suf_exact_mean: float = math.nan    # [N]
    source: str = "solve"               # solve | library (served from an entry) | warm start | cold solve


def profile_stat(values: np.ndarray, reduce) -> float:
    """`reduce` (np.min, np.mean) of a profile [N]; NaN if it is empty."""
    return float(reduce(values)) if values.size else math.nan


class SufStats:
    """suf_min and suf_mean [N] of a result with a per-mesh-point array `suf` (NaN when empty)."""

    suf_min = property(lambda self: profile_stat(self.suf, np.min))
    suf_mean = property(lambda self: profile_stat(self.suf, np.mean))


@dataclass
class SufProfile(SufStats):
    """Smallest unrejectable force per mesh point of a trajectory: the paper's (one linear response, a lower
    bound) and, if computed, the exact one (the largest ball of forces the robot resists)."""

    time: np.ndarray                    # [s] (M,)
    suf: np.ndarray                     # [N] (M,)
    frame: str = ""
    binding: list[str] = field(default_factory=list)
    trajectory_id: str = ""
    suf_exact: np.ndarray = field(default_factory=lambda: np.zeros(0))   # [N] (M,) or empty

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.suf = np.asarray(self.suf, dtype=float)
        self.suf_exact = np.asarray(self.suf_exact, dtype=float)

    suf_exact_min = property(lambda self: profile_stat(self.suf_exact, np.min), doc="[N] NaN if not computed")
    suf_exact_mean = property(lambda self: profile_stat(self.suf_exact, np.mean), doc="[N] NaN if not computed")
