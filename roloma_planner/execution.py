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
    lift_body: str = ""                     # a prop body whose rise is the task's outcome (the bucket)
    expected_lift_m: float | None = None    # [m] its planned rise, measured while the grasp still holds
    min_lift_ratio: float = MIN_PROP_MOTION_RATIO

    @classmethod
    def from_meta(cls, meta: dict) -> "ExecutionSpec":
        raw = dict((meta or {}).get("execution") or {})
        known = set(cls.__dataclass_fields__)
        return cls(**{k: v for k, v in raw.items() if k in known})

    def to_meta(self) -> dict:
        return asdict(self)


def judge(spec: ExecutionSpec, measured: dict) -> dict:
    """The task's outcome from what the robot did. `measured` (from `roloma_sim.outcome.TaskMonitor`):
    outcome (completed | failed | aborted), reason, prop_motion_rad {joint: change}, lift_m {body: rise [m]
    while the grasp held}, grasped (prop or ""), fell, tracking_error_max_rad, late_samples. Returns `measured`
    plus done (bool), why_not (list of reasons), prop_motion_planned_rad / _achieved_rad / _ratio, and for a lift
    lift_planned_m / _achieved_m / _ratio."""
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
    if spec.lift_body and spec.expected_lift_m is not None:
        rise = (measured.get("lift_m") or {}).get(spec.lift_body)
        ratio = float(rise) / spec.expected_lift_m if rise is not None and spec.expected_lift_m > 0 else math.nan
        out.update(lift_planned_m=spec.expected_lift_m, lift_achieved_m=rise, lift_ratio=ratio)
        if rise is None:
            why.append(f"{spec.lift_body}: no rise measured while held")
        elif not (ratio >= spec.min_lift_ratio):
            why.append(f"{spec.lift_body} rose {100 * rise:.1f} cm of the planned {100 * spec.expected_lift_m:.1f} cm "
                       f"({100 * ratio:.0f} % < {100 * spec.min_lift_ratio:.0f} %)")
    err = measured.get("tracking_error_max_rad")
    if err is not None and not (np.isfinite(err) and err <= MAX_TRACKING_ERROR_RAD):
        why.append(f"tracking error {err:.2f} rad > {MAX_TRACKING_ERROR_RAD} rad")
    out["done"] = not why
    out["why_not"] = why
    return out
