"""Executing a planned trajectory in the simulator, in process: the same path as the running system.

`TrajectoryStreamer` is an in-process reference source (what the ROS streamer does over the network):
the trajectory as timed samples (`ReferenceSchedule`) sent `lookahead` s ahead of the sim clock.
`execute_trajectory` runs a plan through it and the robot's control loop, grasps and releases the task's
prop at their sim times (`GraspSteps`), measures the outcome (`TaskMonitor`) and judges it against the
plan (`roloma_planner.execution.judge`). Used by `roloma sim-run`, the push tests and the tests.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence

import numpy as np

from roloma_planner.execution import judge
from roloma_sim import props as props_mod
from roloma_sim.control.loop import tilt_of
from roloma_sim.control.modes import AUTONOMOUS
from roloma_sim.control.reference import GraspSteps, ReferenceSchedule
from roloma_sim.outcome import TaskMonitor
from roloma_sim.simulator import Simulator


class TrajectoryStreamer:
    """Feeds a planned trajectory to a Simulator as timed reference samples, exactly as the ROS streamer
    does (each sample stamped with the sim time at which it applies, sent `lookahead` s ahead of the sim
    clock; same validation, buffer and controller path).

    Attach with `sim.pre_tick_hooks.append(streamer)`; sample 0 applies at sim time `t_start` (default:
    one control period from now); stops after the last sample (or at `stop_at` [s] of trajectory time,
    to test a dying stream). rate_hz: default the controller's rate.
    """

    def __init__(self, traj, sim: Simulator, t_start: float | None = None, trajectory_id: str = "",
                 stop_at: float | None = None, rate_hz: float | None = None, lookahead: float = 0.1):
        self.schedule = ReferenceSchedule(traj, float(rate_hz or sim.ctrl_config.rate_hz),
                                          trajectory_id or str(traj.meta.get("task", "trajectory")),
                                          joint_names=list(sim.robot.joint_names))
        self.schedule.start(sim.t + sim.control_dt if t_start is None else float(t_start))
        self.ref = self.schedule.ref
        self.count = self.schedule.count
        self.t_start = self.schedule.t_start
        self.trajectory_id = self.schedule.trajectory_id
        self.stop_at = stop_at
        self.lookahead = float(lookahead)
        self.sent = 0
        self.results: list[tuple[bool, str]] = []

    @property
    def last(self) -> int:
        """Index of the last sample sent (-1: none)."""
        return self.schedule.next - 1

    @last.setter
    def last(self, k: int) -> None:
        self.schedule.next = k + 1

    @property
    def done(self) -> bool:
        return self.schedule.done

    def __call__(self, sim: Simulator) -> None:
        for k in self.schedule.due(sim.t, self.lookahead, self.stop_at):
            self.sent += 1
            ok, why = sim.submit_reference(self.schedule.sample(k))
            if not ok:
                self.results.append((ok, why))


def task_prop_for(robot, traj) -> props_mod.PropPlacement | None:
    """The prop a trajectory's task manipulates, placed at the trajectory's target (meta)."""
    task = traj.meta.get("task")
    tp = traj.meta.get("task_params") or {}
    if task not in props_mod.TASK_PROPS:
        return None
    return props_mod.task_placement(robot, task, params=tp, target_position=tp.get("target_position"),
                                    target_rotation=tp.get("target_rotation"))


class _ExecutionRecorder:
    """Tick hook: grasp/release at their sim times; per tick the EE error against the planned EE of the
    sample in force (world, m), the base tilt and the prop's joint angle."""

    def __init__(self, sim: Simulator, streamer: TrajectoryStreamer, spec, prop_name: str | None, t_end: float):
        import pinocchio as pin

        robot = sim.robot
        self.streamer, self.prop_name, self.t_end = streamer, prop_name, t_end
        self.steps = GraspSteps(spec, streamer.t_start, streamer.schedule.t_end)
        pdata, fid = robot.model.createData(), robot.frame_id(robot.ee_frame)
        self.ee_plan = np.empty((streamer.count, 3))
        for k in range(streamer.count):
            pin.framesForwardKinematics(robot.model, pdata, streamer.ref["q"][k])
            self.ee_plan[k] = pdata.oMf[fid].translation
        self.joint = spec.prop_joint if prop_name else None
        self.angle0 = self._angle(sim)
        self.rec = {"t": [], "ee_err": [], "tilt": [], "angle": []}
        self.grasp_state = {"ok": False, "message": "no prop to grasp"}

    def _angle(self, sim: Simulator) -> float:
        return sim.prop_angles().get(self.joint, 0.0) if self.joint else 0.0

    def __call__(self, s: Simulator) -> None:
        action = self.steps.poll(s.t)
        if action == "grasp":
            ok, msg = s.grasp(prop=self.prop_name)
            self.steps.grasp_result(ok)
            self.grasp_state.update(ok=ok, message=msg, t=s.t - self.streamer.t_start, attempts=self.steps.attempts)
        elif action == "release":
            s.release()
        k = self.streamer.schedule.index_at(s.t)
        if k < 0 or s.t > self.t_end + 1e-9:
            return
        self.rec["t"].append(s.t - self.streamer.t_start)
        self.rec["ee_err"].append(float(np.linalg.norm(s.ee_position() - self.ee_plan[k])))
        self.rec["tilt"].append(tilt_of(s.q_measured))
        self.rec["angle"].append(self._angle(s))


class _VideoGrabber:
    """Tick hook: a frame every 1/fps s of sim time (headless renderer)."""

    def __init__(self, sim: Simulator, fps: float, size: tuple[int, int]):
        from roloma_sim.render import SceneRenderer

        self.renderer = SceneRenderer(sim.scene, size[0], size[1])
        self.fps, self.next_t, self.frames = float(fps), sim.t, []

    def __call__(self, s: Simulator) -> None:
        if s.t >= self.next_t - 1e-9:
            self.next_t += 1.0 / self.fps
            self.frames.append(self.renderer.render_data(s.data))

    def finish(self, path: str) -> int:
        from roloma_sim.render import write_mp4

        self.renderer.close()
        if self.frames:
            write_mp4(self.frames, path, fps=self.fps)
        return len(self.frames)


def _effective_spec(spec, sim: Simulator, grasp: bool):
    """The execution spec as this scene allows: no such prop here: nothing to grasp or judge it by."""
    if not grasp:
        spec.grasp = False
    prop_name = spec.prop if spec.prop and any(i.name == spec.prop for i in sim.prop_infos) else None
    return (spec if prop_name is not None else type(spec)()), prop_name


def _run_until_ended(sim: Simulator, monitor: TaskMonitor, t_end: float, after: float, realtime: bool,
                     rtf: float) -> tuple[float, float, float]:
    """Simulate to `t_end`, then `after` s and until the task ends (bounded: 2 s of sim time).
    Returns (wall time [s], foot slip [m], foot displacement [m] at t_end)."""
    wall = sim.run(t_end - sim.t, realtime=realtime, rtf=rtf)
    slip, disp = sim.foot_slip(), sim.foot_displacement()
    if after > 0 or monitor.current is not None:
        wall += sim.run(max(after, 0.0), realtime=realtime, rtf=rtf)
        extra = 0.0
        while monitor.current is not None and extra < 2.0:
            wall += sim.run(sim.control_dt, realtime=realtime, rtf=rtf)
            extra += sim.control_dt
    return wall, slip, disp


def execute_trajectory(traj, sim: Simulator | None = None, *, robot=None, props: bool = True,
                       grasp: bool = True, settle: float = 0.25, after: float = 0.0, realtime: bool = False,
                       rtf: float = 1.0, video: str | None = None, video_fps: float = 30.0, video_size=(640, 480),
                       stop_at: float | None = None, hooks: Sequence[Callable[[Simulator], None]] = (),
                       lookahead: float = 0.1) -> dict:
    """Run `traj` (a `roloma_planner.trajectory.Trajectory`) in the simulator through the timed reference
    stream and the robot's control loop, the same path as the running system. Returns metrics (JSON-able):

    outcome (the judged task outcome: done, why_not, prop motion achieved vs planned, grasp, fell,
    tracking error), fell, ee_tracking_error_max_m / _rms_m (measured EE vs the planned EE of the same
    sample, world), prop_angle_change_rad and prop_angle_planned_rad, foot_slip_max_m (sliding at the
    contact points), foot_displacement_max_m (foot centres, includes rolling), base_tilt_max_deg, grasp,
    mode history...

    sim: an existing Simulator (its robot must stand at traj.q[0]); default: a new one in autonomous
    mode with the task's prop at the trajectory's target. after: seconds simulated after the trajectory
    plus `settle` (e.g. to see the switch back to teleop). stop_at: stop the stream at that trajectory
    time. realtime/rtf: pace the simulation at rtf x real time (the result does not depend on it).
    """
    if sim is None:
        if robot is None:
            from roloma_planner.model.robot import load_robot

            robot = load_robot()
        pl = task_prop_for(robot, traj) if props else None
        sim = Simulator(robot, placements=[pl] if pl is not None else [], q0=traj.q[0], mode=AUTONOMOUS,
                        visual=video is not None)
    streamer = TrajectoryStreamer(traj, sim, t_start=sim.t + sim.control_dt, stop_at=stop_at, lookahead=lookahead)
    spec, prop_name = _effective_spec(streamer.schedule.spec, sim, grasp)
    sim.start_task(streamer.trajectory_id, streamer.count)
    monitor = TaskMonitor(sim)
    sim.mark_feet()
    recorder = _ExecutionRecorder(sim, streamer, spec, prop_name, streamer.t_start + traj.duration + settle)
    grabber = _VideoGrabber(sim, video_fps, video_size) if video is not None else None
    added_pre, added = [streamer], [recorder, monitor] + ([grabber] if grabber else []) + list(hooks)
    sim.pre_tick_hooks.extend(added_pre)
    sim.tick_hooks.extend(added)
    try:
        wall, slip, disp = _run_until_ended(sim, monitor, recorder.t_end, after, realtime, rtf)
    finally:
        for h in added_pre:
            sim.pre_tick_hooks.remove(h)
        for h in added:
            sim.tick_hooks.remove(h)
    n_frames = grabber.finish(video) if grabber is not None else 0
    measured = monitor.results[-1] if monitor.results else {
        "trajectory_id": streamer.trajectory_id, "outcome": "running", "reason": "the task did not end",
        "prop_motion_rad": {}, "grasped": sim.grasps.active_prop or "", "fell": bool(sim.fell)}
    outcome = judge(spec, measured)
    return _metrics(traj, sim, streamer, spec, prop_name, recorder, outcome, wall, slip, disp,
                    video if n_frames else None, n_frames)


def _metrics(traj, sim: Simulator, streamer, spec, prop_name, recorder, outcome, wall, slip, disp, video,
             n_frames) -> dict:
    rec = recorder.rec
    ee = np.asarray(rec["ee_err"]) if rec["ee_err"] else np.zeros(1)
    change = float(rec["angle"][-1] - recorder.angle0) if rec["angle"] else 0.0
    q_end, _ = sim.robot_state()
    return {
        "task": traj.meta.get("task"), "duration_s": traj.duration, "fell": bool(sim.fell),
        "outcome": outcome, "done": outcome["done"],
        "ee_tracking_error_max_m": float(ee.max()), "ee_tracking_error_rms_m": float(np.sqrt(np.mean(ee ** 2))),
        "ee_tracking_error_final_m": float(ee[-1]),
        "prop": prop_name, "prop_angle_change_rad": change, "prop_angle_change_deg": math.degrees(change),
        "prop_angle_planned_rad": spec.expected_prop_motion_rad,
        "foot_slip_max_m": float(slip), "foot_displacement_max_m": float(disp),
        "base_tilt_max_deg": math.degrees(max(rec["tilt"])) if rec["tilt"] else 0.0,
        "base_position_final": q_end[:3].tolist(),
        "grasp": recorder.grasp_state,
        "mode_final": sim.mode, "modes": [(round(tr.t, 4), tr.old, tr.new, tr.reason) for tr in sim.modes.history],
        "controller": sim.controller.summary(), "references_rejected": sim.counters["references_rejected"],
        "samples_sent": streamer.sent, "sim_time_s": sim.t, "wall_time_s": wall,
        "real_time_factor": (sim.t - streamer.t_start) / wall if wall > 0 else None,
        "video": video, "video_frames": n_frames,
    }
