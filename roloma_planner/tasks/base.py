"""Common machinery of tasks: parameters from YAML, target poses, reachability, the time profile."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from roloma_planner.config import load_config
from roloma_planner.model.contacts import ContactSchedule
from roloma_planner.model.robot import RobotDescription
from roloma_planner.model.terrain import Terrain, stance_error
from roloma_planner.nlp.transcription import EndEffectorTarget, PlanningError, Problem
from roloma_planner.requests import Pose
from roloma_planner.trajectory import smooth_step


def knot_acceleration(x: np.ndarray, h: float) -> np.ndarray:
    """Second differences of knot values `x` (along axis 0, spacing h [s]): x's acceleration at every knot, zero at
    the first and the last (a path's ends are at rest)."""
    x = np.asarray(x, dtype=float)
    acc = np.zeros_like(x)
    acc[1:-1] = (x[2:] - 2.0 * x[1:-1] + x[:-2]) / h ** 2
    return acc


def grasp_knot_targets(pb: Problem) -> tuple[int, np.ndarray]:
    """The first end-effector target knot (the grasp) and the targets' positions from it on, (N - k0 + 1, 3) [m,
    world]."""
    targets = sorted(pb.ee_targets, key=lambda tg: tg.knot)
    return targets[0].knot, np.array([tg.position for tg in targets], dtype=float)


STANCE_TOLERANCE = 0.02    # [m] a start foot this far from the terrain's surface under it is not standing on it


class UnreachableTarget(PlanningError):
    """A task target the arm cannot reach from the robot's stance."""


@dataclass
class TaskContext:
    """Resolved inputs of a task: robot, start configuration (25), target pose (world), params, the terrain."""

    robot: RobotDescription
    q_start: np.ndarray
    target: pin.SE3
    params: dict
    terrain: Terrain = field(default_factory=Terrain.flat)


class Task:
    """Base class. Subclasses set `name` and implement `path(ctx, s)` and `approach(ctx, s)`:
    the end-effector target position and the world direction of the gripper's approach axis as a
    function of the task phase s in [0, 1]."""

    name = ""
    approach_mode = "align"      # "align": EE axis along approach(); "perpendicular": EE axis ⊥ approach()

    def defaults(self) -> dict:
        return dict(load_config(f"tasks/{self.name}"))

    nullable_params: tuple[str, ...] = ()   # parameters (dotted paths) that may be null

    def resolve_params(self, overrides: dict | None) -> dict:
        """The YAML defaults overridden by `overrides`, each value checked against its default's type
        (`roloma_planner.validation.check_params`: names the field, refuses null, NaN, wrong types)."""
        from roloma_planner.validation import check_params

        return check_params(self.defaults(), overrides, self.nullable_params)

    def default_target(self, robot: RobotDescription, q_start: np.ndarray, params: dict) -> pin.SE3:
        """The target pose from `target_in_base` relative to the start base frame (yaw only)."""
        tb = params["target_in_base"]
        R0 = pin.Quaternion(np.asarray(q_start[3:7])).toRotationMatrix()
        yaw = math.atan2(R0[1, 0], R0[0, 0])
        Ryaw = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        pos = np.array([q_start[0], q_start[1], 0.0]) + Ryaw @ np.array([tb["position"][0], tb["position"][1], 0.0])
        pos[2] = tb["position"][2]
        R = Ryaw @ pin.utils.rpyToMatrix(*np.deg2rad(tb["rpy_deg"]))
        return pin.SE3(R, pos)

    # -- to be provided by subclasses --
    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def approach(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        raise NotImplementedError

    def execution(self, params: dict):
        """What execution needs (`roloma_planner.execution.ExecutionSpec`): the prop, the grasp, the
        prop motion the plan expects. Default: no prop."""
        from roloma_planner.execution import ExecutionSpec

        return ExecutionSpec()

    def validate_params(self, params: dict) -> None:
        from roloma_planner.validation import ValidationError, check_problem_size

        for key in ("duration", "rate_hz", "reach_time", "hold_time"):
            if not (isinstance(params[key], (int, float)) and math.isfinite(params[key])):
                raise PlanningError(f"{key} must be a finite number")
        check_problem_size(float(params["duration"]), float(params["rate_hz"]))
        for key in ("reach_time", "hold_time", "pos_tol"):
            if key in params and params[key] is not None and params[key] < 0:
                raise ValidationError(f"params_json.{key}: {params[key]} must be >= 0")
        tol = params.get("angle_tol_deg")
        if tol is not None and not 0.0 <= float(tol) <= 180.0:
            raise ValidationError(f"params_json.angle_tol_deg: {tol} outside 0..180 deg")
        if params["duration"] <= params["reach_time"] + params["hold_time"] - 1e-9 or \
                (params["hold_time"] > 0 and params["duration"] <= params["reach_time"] + params["hold_time"]):
            raise PlanningError(f"duration {params['duration']} s leaves no time after reach "
                                f"({params['reach_time']} s) and hold ({params['hold_time']} s)")
        if not 5.0 <= params["rate_hz"] <= 1000.0:
            raise PlanningError(f"rate_hz {params['rate_hz']} outside 5..1000 Hz")

    # -- building the problem --
    def problem(self, robot: RobotDescription, q_start: np.ndarray, target: Pose | None = None,
                params: dict | None = None, objective: str = "baseline", start: str = "fixed",
                terrain: Terrain | None = None) -> Problem:
        """The NLP for this task. Raises PlanningError / UnreachableTarget with a clear reason.

        terrain: what the feet stand on (default flat ground z = 0): each start foot must be on its surface (within
        STANCE_TOLERANCE), and its friction pyramid is turned to the surface's normal there."""
        p = self.resolve_params(params)
        self.validate_params(p)
        q_start = np.asarray(q_start, dtype=float)
        if q_start.shape != (robot.nq,) or not np.all(np.isfinite(q_start)):
            raise PlanningError(f"start configuration must be {robot.nq} finite numbers")
        if target is not None:
            reason = target.validate()
            if reason:
                raise PlanningError(reason)
            T = pin.SE3(pin.Quaternion(target.quaternion / np.linalg.norm(target.quaternion)).toRotationMatrix(),
                        target.position)
        else:
            T = self.default_target(robot, q_start, p)
        terrain = Terrain.flat() if terrain is None else terrain
        ctx = TaskContext(robot, q_start, T, p, terrain)
        dur, rate = float(p["duration"]), float(p["rate_hz"])
        N = int(round(dur * rate))
        h = dur / N
        t = np.arange(N + 1) * h
        s = (t - p["reach_time"]) / max(dur - p["reach_time"] - p["hold_time"], 1e-9)
        knots = np.nonzero(t >= p["reach_time"] - 1e-9)[0]
        sk, _ = smooth_step(s[knots])
        pts = self.path(ctx, sk)
        dirs = self.approach(ctx, sk)
        self.check_reachable(ctx, pts)
        if p.get("ee_approach_axis") is None or dirs is None:
            targets = [EndEffectorTarget(int(k), pts[i], float(p["pos_tol"])) for i, k in enumerate(knots)]
        else:
            axis = np.asarray(p["ee_approach_axis"], dtype=float)
            tol = math.radians(float(p["angle_tol_deg"]))
            targets = [EndEffectorTarget(int(k), pts[i], float(p["pos_tol"]), axis, dirs[i], tol,
                                         self.approach_mode) for i, k in enumerate(knots)]
        feet = robot.foot_positions(q_start)
        worst, dz = stance_error(terrain, feet)
        if abs(dz) > STANCE_TOLERANCE:
            raise PlanningError(f"the start configuration's {robot.legs[worst]} foot is {100 * dz:+.1f} cm from the "
                                f"{'ground' if terrain.is_flat else 'terrain'}'s surface under it: plan from a stance "
                                f"with all four feet on it")
        schedule = ContactSchedule.all_stance(N, feet, robot.mu, terrain.under_feet(feet)[1])
        params_meta = {k: v for k, v in p.items() if k != "target_in_base"}
        params_meta["target_position"] = T.translation.tolist()
        params_meta["target_rotation"] = T.rotation.tolist()
        pb = Problem(robot, q_start, dur, rate, schedule, targets, objective, task=self.name,
                     task_params=params_meta, start=start, execution=self.execution(p).to_meta())
        return self.refine(pb, ctx)

    def refine(self, pb: Problem, ctx: TaskContext) -> Problem:
        """Task-specific additions to the common problem (a contact schedule, a load at the gripper): default none."""
        return pb

    def check_reachable(self, ctx: TaskContext, points: np.ndarray, base_motion: float = 0.15) -> None:
        """UnreachableTarget if a target point is farther from the arm's shoulder than the arm's
        stretched length plus `base_motion` [m], or below the ground."""
        rb = ctx.robot
        m = rb.model
        d = m.createData()
        pin.forwardKinematics(m, d, ctx.q_start)
        arm_ids = [m.getJointId(j) for j in rb.arm_joints]
        shoulder = d.oMi[arm_ids[1]].translation
        reach = sum(np.linalg.norm(m.jointPlacements[i].translation) for i in arm_ids[2:])
        reach += np.linalg.norm(m.frames[rb.frame_id(rb.ee_frame)].placement.translation)
        dist = np.linalg.norm(points - shoulder, axis=1)
        worst = int(np.argmax(dist))
        if dist[worst] > reach + base_motion:
            raise UnreachableTarget(
                f"{self.name}: target point {np.round(points[worst], 3).tolist()} is {dist[worst]:.2f} m from "
                f"the arm's shoulder; the arm reaches {reach:.2f} m (+{base_motion:.2f} m of base motion) "
                f"from this stance — move the robot closer or the target")
        if np.min(points[:, 2]) < 0.05:
            raise UnreachableTarget(f"{self.name}: target point below 5 cm above the ground")
