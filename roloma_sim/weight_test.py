"""The incremental-weight test (paper Sec. 4.6): one rope-pull plan, made for one bucket mass, executed with the
bucket heavier each trial until the lift fails.

Each trial is a fresh simulator with the bucket's mass set (`models/props/bucket.xml`'s `bucket_bucket_mass`) and
the plan executed as `roloma sim-run` does (`execute_trajectory`: the timed reference stream, the 400 Hz
controller, the grasp at the end of the reach). A trial lifts when the task is done as judged from the robot (the
bucket rose >= the task's fraction of the planned rise while the grasp held, no fall). How a failed trial failed,
from what the simulator measured, first that applies: the robot fell; a foot slipped more than `slip_threshold`;
some joint's torque was at its limit for more than `saturation_time`; else the arm yielded (the gripper lagged the
plan: the PD's stiffness is what gave, the largest lag is reported). The gripper is a weld in the simulator: it
cannot slip, so the paper's failure (the handle slipped out of the gripper at 5.1 kg) cannot happen here; the weld's
largest force is reported instead.
"""
from __future__ import annotations

import numpy as np

from roloma_sim.control.modes import AUTONOMOUS
from roloma_sim.execute import execute_trajectory, task_prop_for
from roloma_sim.simulator import Simulator


class _Watch:
    """Tick hook: time [s] some joint's torque has been at its limit (longest run), the weld's largest force [N]."""

    def __init__(self, sim: Simulator):
        self.at_limit = np.zeros(sim.robot.nj)
        self.longest_saturation_s = 0.0
        self.weld_force_max_n = 0.0

    def __call__(self, s: Simulator) -> None:
        self.at_limit = np.where(s.controller.at_limit, self.at_limit + s.control_dt, 0.0)
        self.longest_saturation_s = max(self.longest_saturation_s, float(self.at_limit.max()))
        f = s.grasps.constraint_force(s.data)
        if f is not None:
            self.weld_force_max_n = max(self.weld_force_max_n, float(np.linalg.norm(f[:3])))


def run_weight_trial(traj, mass_kg: float, robot=None, slip_threshold: float = 0.02,
                     saturation_time: float = 0.1) -> dict:
    """Execute the rope-pull plan `traj` with a bucket of `mass_kg` [kg]. Returns the trial's row (JSON-able)."""
    if robot is None:
        from roloma_planner.model.robot import load_robot

        robot = load_robot()
    pl = task_prop_for(robot, traj)
    if pl is None or pl.kind != "bucket":
        raise ValueError(f"not a rope pull: task '{traj.meta.get('task')}' has no bucket")
    pl.params["bucket_mass"] = float(mass_kg)
    sim = Simulator(robot, placements=[pl], q0=traj.q[0], mode=AUTONOMOUS)
    watch = _Watch(sim)
    m = execute_trajectory(traj, sim, hooks=[watch])
    o = m["outcome"]
    if o["done"]:
        failure = "none"
    elif m["fell"]:
        failure = "fall"
    elif not m["grasp"].get("ok"):
        failure = "no grasp"
    elif m["foot_slip_max_m"] > slip_threshold:
        failure = "foot slip"
    elif watch.longest_saturation_s > saturation_time:
        failure = "torque saturation"
    else:
        failure = "arm yields"
    return {"mass_kg": float(mass_kg), "lifted": bool(o["done"]), "failure": failure,
            "why_not": o.get("why_not", []), "lift_m": o.get("lift_achieved_m"),
            "lift_planned_m": o.get("lift_planned_m"), "ee_lag_max_m": m["ee_tracking_error_max_m"],
            "foot_slip_max_m": m["foot_slip_max_m"], "base_tilt_max_deg": m["base_tilt_max_deg"],
            "fell": m["fell"], "saturation_longest_s": watch.longest_saturation_s,
            "weld_force_max_n": watch.weld_force_max_n}


def run_weight_test(traj, start_kg: float = 1.1, step_kg: float = 1.0, max_trials: int = 10, robot=None,
                    progress=None) -> list[dict]:
    """Trials at start_kg, start_kg + step_kg, ... until the first failure (or max_trials). Rows in order."""
    rows = []
    for i in range(int(max_trials)):
        mass = start_kg + i * step_kg
        row = run_weight_trial(traj, mass, robot=robot)
        rows.append(row)
        if progress is not None:
            progress(f"weights: {mass:.1f} kg {'lifted' if row['lifted'] else 'failed: ' + row['failure']}"
                     f" (rise {100 * (row['lift_m'] or 0.0):.1f} cm, gripper lag {100 * row['ee_lag_max_m']:.1f} cm)")
        if not row["lifted"]:
            break
    return rows
