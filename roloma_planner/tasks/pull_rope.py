"""pull_rope: loco-manipulation — the gripper pulls a rope handle backwards along a line while the
robot steps backwards with a prescribed static crawl gait (paper Sec. 4.6, Fig. 7-8).

The task builds its own contact schedule: one foot swings at a time (order `gait`), each step lands
`step_length` behind its previous foothold (along −x of the start base frame, on the terrain's surface), with
four-foot support phases between steps for the CoM to move over the next support triangle.
"""
from __future__ import annotations


import numpy as np

from roloma_planner.model.contacts import ContactSchedule
from roloma_planner.model.geometry import heading_rotation, rot_z, yaw_of
from roloma_planner.model.robot import RobotDescription
from roloma_planner.model.terrain import Terrain
from roloma_planner.nlp.transcription import PlanningError, Problem
from roloma_planner.tasks.base import Task, TaskContext, grasp_knot_targets, knot_acceleration

LEGS = ("LF", "LH", "RF", "RH")


def step_times(params: dict) -> list[tuple[str, float, float]]:
    """[(leg, lift-off [s], touch-down [s])] of every step, in order."""
    out = []
    t = float(params["first_step"])
    sw, sup = float(params["swing_duration"]), float(params["support_duration"])
    for _ in range(int(params["cycles"])):
        for leg in params["gait"]:
            out.append((leg, t, t + sw))
            t += sw + sup
    return out


def crawl_schedule(robot: RobotDescription, q_start: np.ndarray, params: dict, n_intervals: int,
                   duration: float, terrain: Terrain | None = None) -> tuple[ContactSchedule, list[dict]]:
    """The static crawl schedule (all feet in stance at q_start's footholds, then one swing per step, each landing on
    the terrain's surface (default flat ground) with its normal) and a list of the steps {leg, foot, start, end
    (intervals), foothold}."""
    terrain = Terrain.flat() if terrain is None else terrain
    feet = robot.foot_positions(q_start)
    back = heading_rotation(q_start) @ np.array([-1.0, 0.0, 0.0]) * float(params["step_length"])
    sched = ContactSchedule.all_stance(n_intervals, feet, robot.mu, terrain.under_feet(feet)[1])
    current = feet.copy()
    steps = []
    for leg, t0, t1 in step_times(params):
        f = robot.legs.index(leg)
        k0, k1 = int(round(t0 / duration * n_intervals)), int(round(t1 / duration * n_intervals))
        if k1 - k0 < 2:
            raise PlanningError(f"step of {leg} at {t0:.2f}-{t1:.2f} s spans fewer than two intervals "
                                f"at this rate; raise rate_hz or swing_duration")
        new = current[f] + back
        new[2], normal = terrain.surface(float(new[0]), float(new[1]))
        try:
            sched = sched.with_swing(f, k0, k1, new, normal)
        except ValueError as e:
            raise PlanningError(f"gait step {leg} [{t0:.2f}, {t1:.2f}] s: {e}") from None
        current[f] = new
        steps.append({"leg": leg, "foot": f, "start": k0, "end": k1, "t_start": t0, "t_end": t1,
                      "foothold": new.tolist()})
    return sched, steps


def rope_load(robot: RobotDescription, pb: Problem, target_position, target_rotation) -> tuple[np.ndarray, float]:
    """The rope's pull on the gripper per interval (N, 3) [N, world] and the bucket's planned rise [m].

    The rope runs from the handle (the gripper, at its planned path) to the pulley's inlet P = target +
    R_yaw [pulley_distance, 0, pulley_height] and over it down to the bucket, which rises by as much as the
    handle-pulley length L grows. From the grasp on (the first path knot) the tension is m (g + L̈), along the
    rope towards P; before it the rope is slack (0)."""
    p = pb.task_params
    R_yaw = rot_z(yaw_of(np.asarray(target_rotation, dtype=float).reshape(3, 3)))   # as the prop's frame
    P = np.asarray(target_position, dtype=float) + R_yaw @ np.array(
        [float(p["pulley_distance"]), 0.0, float(p["pulley_height"])])
    k0, handle = grasp_knot_targets(pb)                                        # knots k0..N
    L = np.linalg.norm(P - handle, axis=1)
    g = float(np.linalg.norm(robot.model.gravity.linear))
    acc = knot_acceleration(L, pb.h)
    load = np.zeros((pb.n_intervals, 3))
    for i, k in enumerate(range(k0, pb.n_intervals)):
        load[k] = float(p["bucket_mass"]) * (g + acc[i]) * (P - handle[i]) / L[i]
    return load, float(L[-1] - L[0])


class PullRope(Task):
    name = "pull_rope"

    def execution(self, params: dict):
        """Grasp the handle at the end of the reach phase; the bucket rises by the planned rope length
        (set in `problem`, from the path), measured while the grasp holds (rope slack and stretch, the gripper's
        tracking: at least 90 %)."""
        from roloma_planner.execution import ExecutionSpec

        return ExecutionSpec(prop="bucket", grasp=True, grasp_at_s=float(params["reach_time"]),
                             lift_body="bucket_bucket", min_lift_ratio=0.9)

    def validate_params(self, params: dict) -> None:
        super().validate_params(params)
        gait = params["gait"]
        if not isinstance(gait, (list, tuple)) or not gait or any(g not in LEGS for g in gait):
            raise PlanningError(f"gait must be a list of legs out of {LEGS}, not {gait!r}")
        if int(params["cycles"]) < 0:
            raise PlanningError("cycles must be >= 0")
        for key in ("swing_duration", "support_duration", "first_step"):
            if not float(params[key]) > 0:
                raise PlanningError(f"{key} must be > 0")
        steps = step_times(params)
        if steps and steps[-1][2] >= float(params["duration"]) - 1e-9:
            raise PlanningError(f"the last step ends at {steps[-1][2]:.2f} s, after the motion "
                                f"({params['duration']} s): lengthen duration or shorten the gait")
        if not 0.0 <= float(params["step_length"]) <= 0.3:
            raise PlanningError(f"step_length {params['step_length']} m outside 0..0.3 m")
        if not 0.0 <= float(params["bucket_mass"]) <= 50.0:
            raise PlanningError(f"bucket_mass {params['bucket_mass']} kg outside 0..50 kg")
        if not (0.2 <= float(params["pulley_distance"]) <= 3.0 and 0.05 <= float(params["pulley_height"]) <= 2.0):
            raise PlanningError("pulley_distance must be 0.2..3 m and pulley_height 0.05..2 m")
        if not 0.0 <= float(params["pull_distance"]) <= 1.0:
            raise PlanningError(f"pull_distance {params['pull_distance']} m outside 0..1 m")
        d = np.asarray(params["pull_direction_in_base"], dtype=float)
        if d.shape != (3,) or not np.linalg.norm(d) > 0:
            raise PlanningError("pull_direction_in_base must be a non-zero 3-vector")

    def _line(self, ctx: TaskContext) -> np.ndarray:
        d = heading_rotation(ctx.q_start) @ np.asarray(ctx.params["pull_direction_in_base"], dtype=float)
        return d / np.linalg.norm(d)

    def path(self, ctx: TaskContext, s: np.ndarray) -> np.ndarray:
        """Handle positions [m, world]: start + s · pull_distance · direction."""
        d = self._line(ctx) * float(ctx.params["pull_distance"])
        return ctx.target.translation + np.asarray(s)[:, None] * d

    def approach(self, ctx: TaskContext, s: np.ndarray):
        a = ctx.params.get("approach_in_base")
        if a is None:
            return None
        d = heading_rotation(ctx.q_start) @ np.asarray(a, dtype=float)
        return np.tile(d / np.linalg.norm(d), (len(s), 1))

    def refine(self, pb: Problem, ctx: TaskContext) -> Problem:
        p = pb.task_params
        sched, steps = crawl_schedule(ctx.robot, ctx.q_start, p, pb.n_intervals, pb.duration, ctx.terrain)
        pb.schedule = sched
        pb.swing_clearance = float(p["swing_clearance"])
        pb.task_params = dict(p, steps=steps)
        pb.ee_load, lift = rope_load(ctx.robot, pb, p["target_position"], p["target_rotation"])
        pb.execution = dict(pb.execution, expected_lift_m=lift)
        return pb
