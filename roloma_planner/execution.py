"""Executing a planned trajectory on one clock: the robot's (simulated) time. No ROS, no MuJoCo.

One path, used by `roloma sim-run` (in process) and by the running system (the ROS streamer):

- `ExecutionSpec`: what a task needs at execution time, written by the task into the trajectory's
  meta (`meta["execution"]`): which prop it manipulates (and its hinge joint), when to grasp it and
  for how long to retry, and the prop motion the plan expects.
- `ReferenceSchedule`: the trajectory as 400 Hz reference samples, each stamped with the robot time
  [s] at which it applies (`t_start + k / rate`). A source sends every sample whose stamp is within
  `lookahead` of the robot's clock (`due(now, lookahead)`): the controller buffers them and applies
  each at its stamp, so the motion runs at the robot's pace whatever the host's (a simulator at
  0.3x real time plays it 0.3x as fast in wall time, identically in robot time).
- `GraspSteps`: when to ask for the grasp (end of the reach phase, retried for `grasp_window_s`) and
  the release (end of the trajectory), in robot time.
- `judge(spec, measured)`: the truthful outcome. The measurement comes from the robot (the simulator's
  task monitor, `roloma_sim.outcome`): completed or not, prop motion achieved against planned, grasp,
  fall, largest tracking error. "done" only if the robot did the task.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from roloma_planner.requests import JointReferenceSample

MIN_PROP_MOTION_RATIO = 0.95      # a prop task is done when the prop moved >= this fraction of the plan
MAX_TRACKING_ERROR_RAD = 0.5      # [rad] a joint farther than this from its reference: not done


@dataclass
class ExecutionSpec:
    """Execution-time facts of a task (trajectory time [s], angles [rad])."""

    prop: str = ""                          # prop name in the scene ("" = none)
    prop_joint: str = ""                    # the prop's hinge joint whose motion is the task's outcome
    grasp: bool = False                     # grasp the prop at `grasp_at_s`
    grasp_at_s: float = 0.0                 # [s] trajectory time of the grasp (end of the reach phase)
    grasp_window_s: float = 0.4             # [s] keep asking this long (the gripper may still be a bit off)
    release_at_end: bool = True             # release the grasp after the last sample
    expected_prop_motion_rad: float | None = None   # planned change of the prop joint (signed)
    min_prop_motion_ratio: float = MIN_PROP_MOTION_RATIO

    @classmethod
    def from_meta(cls, meta: dict) -> "ExecutionSpec":
        raw = dict((meta or {}).get("execution") or {})
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in raw.items() if k in known})

    def to_meta(self) -> dict:
        return asdict(self)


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


def judge(spec: ExecutionSpec, measured: dict) -> dict:
    """The task's outcome from what the robot did. `measured` (from `roloma_sim.outcome.TaskMonitor`):
    outcome (completed | failed | aborted), reason, prop_motion_rad {joint: change}, grasped (prop or ""),
    fell, tracking_error_max_rad, late_samples. Returns `measured` plus done (bool), why_not (list of
    reasons), prop_motion_planned_rad / _achieved_rad / _ratio."""
    out = dict(measured)
    out.update(prop=spec.prop, prop_joint=spec.prop_joint)
    why = []
    if measured.get("outcome") != "completed":
        why.append(f"not completed: {measured.get('outcome', '?')} ({measured.get('reason', '')})")
    if measured.get("fell"):
        why.append("the robot fell")
    if spec.grasp and spec.prop and measured.get("grasped") != spec.prop:
        why.append(f"no grasp of the {spec.prop} was made")
    planned = spec.expected_prop_motion_rad
    if spec.prop_joint and planned is not None:
        achieved = float((measured.get("prop_motion_rad") or {}).get(spec.prop_joint, 0.0))
        ratio = achieved / planned if abs(planned) > 1e-9 else math.nan
        out.update(prop_motion_planned_rad=planned, prop_motion_achieved_rad=achieved,
                   prop_motion_planned_deg=math.degrees(planned), prop_motion_achieved_deg=math.degrees(achieved),
                   prop_motion_ratio=ratio)
        if not (ratio >= spec.min_prop_motion_ratio):
            why.append(f"{spec.prop_joint} moved {math.degrees(achieved):.1f} deg of the planned "
                       f"{math.degrees(planned):.1f} deg ({100 * ratio:.0f} % < {100 * spec.min_prop_motion_ratio:.0f} %)")
    err = measured.get("tracking_error_max_rad")
    if err is not None and not (np.isfinite(err) and err <= MAX_TRACKING_ERROR_RAD):
        why.append(f"tracking error {err:.2f} rad > {MAX_TRACKING_ERROR_RAD} rad")
    out["done"] = not why
    out["why_not"] = why
    return out
