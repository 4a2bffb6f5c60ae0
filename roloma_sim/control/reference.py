"""The reference stream of the control loop: one command type and its schedule, in robot time.

- `JointReferenceSample`: one controller reference (positions, velocities, feed-forward torques of the
  joints) stamped with the robot time at which it applies; the type shared by the planner's streamer,
  the simulator's in-process streamer and the controller (like ros2_control's command interfaces).
- `ReferenceSchedule`: a planned trajectory as such samples at the controller's rate, each stamped
  `t_start + k / rate` [s]; a source sends every sample whose stamp is within `lookahead` of the robot's
  clock (`due(now, lookahead)`), so the motion runs at the robot's pace whatever the host's.
- `GraspSteps`: when to ask for the grasp and the release of a task's prop, in robot time (from the
  task's `roloma_planner.execution.ExecutionSpec`).
No MuJoCo and no ROS here.
"""
from __future__ import annotations

import math

from dataclasses import dataclass

import numpy as np

from roloma_planner.execution import ExecutionSpec


@dataclass
class JointReferenceSample:
    """One controller reference: joint positions [rad], velocities [rad/s], feed-forward torques [N m]."""

    t: float                            # [s] time at which it applies
    names: list[str]
    position: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray
    index: int = 0
    count: int = 0
    trajectory_id: str = ""


class ReferenceSchedule:
    """A trajectory as timed reference samples in robot time.

    traj: `roloma_planner.trajectory.Trajectory`; rate_hz: sample rate (the controller's, 400 Hz);
    t_start: robot time [s] of sample 0 (set later with `start(t)` if None). Samples are sent once each,
    in order (`next` is the first one not yet sent)."""

    def __init__(self, traj, rate_hz: float, trajectory_id: str = "", t_start: float | None = None,
                 joint_names: list[str] | None = None):
        self.rate = float(rate_hz)
        self.ref = traj.resample(self.rate)
        self.count = len(self.ref["t"])
        self.duration = float(self.ref["t"][-1])
        self.trajectory_id = trajectory_id or str(traj.meta.get("trajectory_id") or traj.meta.get("task") or "trajectory")
        self.names = list(joint_names or traj.meta.get("joint_names") or [])
        self.spec = ExecutionSpec.from_meta(traj.meta)
        self.t_start = t_start
        self.next = 0

    def start(self, t_start: float) -> None:
        self.t_start = float(t_start)
        self.next = 0

    def stamp(self, k: int) -> float:
        """[s] robot time at which sample k applies."""
        return self.t_start + float(self.ref["t"][k])

    def index_at(self, t: float) -> int:
        """Index of the sample in force at robot time t (-1: before the first)."""
        if t < self.t_start - 1e-9:
            return -1
        return min(self.count - 1, int(math.floor((t - self.t_start) * self.rate + 1e-6)))

    @property
    def t_end(self) -> float:
        return self.t_start + self.duration

    @property
    def done(self) -> bool:
        return self.next >= self.count

    def due(self, now: float, lookahead: float = 0.0, stop_at: float | None = None) -> range:
        """Indices of the samples not yet sent whose stamp is <= now + lookahead (and, with `stop_at`,
        whose trajectory time is <= stop_at: a stream cut short). Marks them sent."""
        if self.t_start is None:
            raise RuntimeError("ReferenceSchedule.start(t) first")
        horizon = now + lookahead - self.t_start + 1e-9
        if stop_at is not None:
            horizon = min(horizon, stop_at + 1e-9)
        k1 = min(self.count, int(math.floor(horizon * self.rate + 1e-6)) + 1) if horizon >= 0 else 0
        k0 = self.next
        if k1 > k0:
            self.next = k1
            return range(k0, k1)
        return range(0)

    def sample(self, k: int) -> JointReferenceSample:
        r = self.ref
        return JointReferenceSample(t=self.stamp(k), names=self.names, position=r["q_joints"][k],
                                    velocity=r["v_joints"][k], effort=r["tau"][k], index=k, count=self.count,
                                    trajectory_id=self.trajectory_id)


class GraspSteps:
    """When to grasp and release, in robot time. `poll(now)` returns "grasp", "release" or None; report
    the grasp's result with `grasp_result(ok)`. Asks again every `retry_s` within the window."""

    def __init__(self, spec: ExecutionSpec, t_start: float, t_end: float, retry_s: float = 0.02):
        self.spec, self.t_start, self.t_end, self.retry_s = spec, float(t_start), float(t_end), float(retry_s)
        self.grasped = False
        self.grasp_done = not (spec.grasp and spec.prop)
        self.released = not (spec.grasp and spec.prop and spec.release_at_end)
        self.attempts = 0
        self.pending = False
        self._next_ask = self.t_start + spec.grasp_at_s

    def poll(self, now: float) -> str | None:
        if not self.grasp_done and not self.pending and now >= self._next_ask - 1e-9:
            if now > self.t_start + self.spec.grasp_at_s + self.spec.grasp_window_s + 1e-9:
                self.grasp_done = True
            else:
                self.pending = True
                self.attempts += 1
                self._next_ask = now + self.retry_s
                return "grasp"
        if self.grasp_done and not self.released and now >= self.t_end - 1e-9:
            self.released = True
            return "release" if self.grasped else None
        return None

    def grasp_result(self, ok: bool) -> None:
        self.pending = False
        if ok:
            self.grasped = True
            self.grasp_done = True

    @property
    def finished(self) -> bool:
        return self.grasp_done and self.released and not self.pending
