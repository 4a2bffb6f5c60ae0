"""What the robot did during each task, measured in the simulator (the ground truth).

`TaskMonitor` is a tick hook of `Simulator`: it follows the mode switcher's tasks (a task starts with
autonomous execution of a trajectory and ends completed, failed or aborted) and measures, per task:
- outcome and reason (from the mode switcher: completed = last sample applied and held);
- every prop hinge's change over the task [rad];
- every free prop body's rise [m] (height above its height at the start) at the last tick the grasp held (a
  bucket lifted by a rope falls back once the handle is released);
- the prop grasped during the task ("" = none);
- whether the robot fell (base tilt beyond the limit or the base on the ground);
- the largest joint tracking error |q_ref - q| [rad] while the controller tracked the stream;
- samples that arrived late (after their time) or never (index gaps), and sim time of start and end [s].
`judge` (roloma_planner.execution) compares this with what the plan expected. Used by `roloma sim-run`
(execute_trajectory) and by the simulator node, which publishes each result on /roloma/sim/outcome.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

from roloma_sim.control.controller import TRACKING, TRANSITION


class TaskMonitor:
    def __init__(self, sim, on_outcome: Callable[[dict], None] | None = None):
        self.sim = sim
        self.on_outcome = on_outcome
        self.current: dict | None = None
        self.results: list[dict] = []
        self._task_obj = None

    def __call__(self, sim) -> None:
        task = sim.modes.task
        if task is not None and task is not self._task_obj:
            if self.current is not None:           # replaced by a new trajectory
                self._finish(sim, "aborted", "replaced by a new trajectory")
            self._task_obj = task
            self.current = {"trajectory_id": task.task_id, "t_start": sim.t, "props0": sim.prop_angles(),
                            "heights0": {b: float(p[2]) for b, p in sim.prop_positions().items()}, "lift": {},
                            "grasped": "", "fell": False, "tracking_error_max_rad": 0.0,
                            "late0": sim.controller.counters["late"],
                            "missing0": sim.controller.counters["missing"], "tracked_ticks": 0}
        cur = self.current
        if cur is None:
            return
        if sim.grasps.active and not cur["grasped"]:
            cur["grasped"] = sim.grasps.active_prop or ""
        if sim.grasps.active and cur["heights0"]:
            cur["lift"] = {b: float(p[2]) - cur["heights0"][b] for b, p in sim.prop_positions().items()
                           if b in cur["heights0"]}
        if sim.fell:
            cur["fell"] = True
        c = sim.controller
        if c.status in (TRACKING, TRANSITION):
            err = float(np.max(np.abs(c.applied.q - sim.q_measured[7:])))
            if err > cur["tracking_error_max_rad"]:
                cur["tracking_error_max_rad"] = err
            cur["tracked_ticks"] += 1
        if task is None:                            # ended this tick
            last = sim.modes.last_task
            outcome = last.outcome if last is not None and last.task_id == cur["trajectory_id"] else "aborted"
            reason = sim.modes.history[-1].reason if sim.modes.history else ""
            self._finish(sim, outcome, reason)

    def _finish(self, sim, outcome: str, reason: str) -> None:
        cur, self.current, self._task_obj = self.current, None, None
        props = sim.prop_angles()
        res = {"trajectory_id": cur["trajectory_id"], "outcome": outcome, "reason": reason,
               "prop_motion_rad": {j: float(props[j] - a) for j, a in cur["props0"].items() if j in props},
               "lift_m": cur["lift"], "grasped": cur["grasped"], "fell": bool(cur["fell"] or sim.fell),
               "tracking_error_max_rad": cur["tracking_error_max_rad"],
               "late_samples": int(sim.controller.counters["late"] - cur["late0"]),
               "missing_samples": int(sim.controller.counters["missing"] - cur["missing0"]),
               "sim_time_start_s": cur["t_start"], "sim_time_end_s": sim.t}
        self.results.append(res)
        if self.on_outcome is not None:
            self.on_outcome(res)
