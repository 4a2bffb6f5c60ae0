"""The planner node: task services that plan (and execute) whole-body motions. A thin rclpy adapter
over `roloma_planner.planner` — all planning logic lives in the ROS-free core.

    python -m roloma_planner.ros.nodes.planner [--ros-args -p config:=system]

Services (names from config/system.yaml):
  /roloma/<task>     roloma_msgs/TaskRequest   one per task (turn_wheel, pull_lever, reach_point, ...)
  /roloma/plan       roloma_msgs/TaskRequest   any task, named in the request
  /roloma/analyze    roloma_msgs/AnalyzeTrajectory   SUF of the last (or a given .npz) trajectory
Published: SolverProgress while solving; after a successful solve the JointTrajectory, SufProfile and
SUF sphere MarkerArray (all latched); during execution a 400 Hz JointReference stream; a latched
JSON status. Subscribed: the mode and the streamer's status; while a request is prepared only, joint
states + odometry (start state) and the mocap poses (targets). Runs SCHED_BATCH: solves yield the CPU to the
400 Hz streamer and the simulator.

Requests are validated before anything else; a request while another plans or executes, an unknown
task, NaN or a non-unit quaternion, an unreachable target, a robot that is not at rest, or a solver
failure returns success=false with the reason; nothing is executed from a failed solve.
`params_json` may carry `"solver_options": {...}` (e.g. {"max_iter": 100}) passed to the NLP solver.
"""
from __future__ import annotations

import contextlib
import json
import os
import threading
import time
import uuid
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from roloma_planner.ros.qos import LATCHED, LATCHED_OUTCOMES
from roloma_planner.ros.runtime import GuardedNode
from roloma_msgs.msg import SolverProgress, SufProfile, WholeBodyTrajectory
from roloma_msgs.action import RunTask
from roloma_msgs.srv import AnalyzeTrajectory, TaskRequest
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from roloma_msgs_py.convert import (joint_trajectory_to_msg, suf_markers_to_msg, suf_profile_to_msg,
                                    task_request_from_msg, task_result_to_msg, time_from_msg, trajectory_to_msg)
from roloma_planner.ros.parameters import node_settings
from roloma_planner.ros.settings import Planner
from roloma_planner.planner import plan, plan_exact_suf
from roloma_planner.model.robot import load_robot
from roloma_planner.model.terrain import Terrain
from roloma_planner.tasks import TASKS
from roloma_planner.trajectory import Trajectory
from roloma_planner.nlp.transcription import PlanningError
from roloma_planner.requests import Pose, TaskResult
from roloma_planner.requests import SufProfile as SufProfileData
from roloma_planner.validation import ValidationError, check_solver_options, check_string, load_trajectory_checked

def rss_mb() -> float:
    """[MiB] resident memory of this process (Linux /proc; 0 where unavailable)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2 ** 20
    except (OSError, ValueError, IndexError):
        return 0.0


SIM_SILENT_S = 30.0      # [s, wall] no simulator status for this long while executing: the simulator is gone


class PlannerNode(GuardedNode):
    def __init__(self):
        super().__init__("roloma_planner")
        own = [n for n in Planner.RUNTIME if not n.startswith("stream_")]   # (the stream_*: the streamer's)
        cfg, self.params = node_settings(self, "planner", lambda p: setattr(self, "pcfg", p), own)
        self.cfg = cfg
        T, S = cfg.topics, cfg.services
        self.pcfg = self.params.settings
        self.boot = uuid.uuid4().hex[:8]
        self.robot = load_robot()
        self.lock = threading.Lock()
        self.busy = ""                          # "" | "planning" | "executing"
        self.closing = False
        self.js: bytes | None = None               # latest serialized JointState
        self.js_time = 0.0
        self.odom: bytes | None = None             # latest serialized Odometry
        self.odom_time = 0.0
        self.mode = ""
        self.mocap: dict[str, PoseStamped] = {}
        self.last: Trajectory | None = None
        self.worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="solver")
        self.executing = ""                     # trajectory id being executed by the streamer
        self.stream_started = threading.Event()
        self.stream_done = threading.Event()
        self.stream_refused = ""
        self.last_status: dict = {}
        self._init_interfaces(T, S)
        self._status("idle")
        self.get_logger().info(f"planner ready: tasks {', '.join(TASKS)}")

    def _init_interfaces(self, T, S) -> None:
        """Subscriptions, publishers, services, the action and the clients of the streamer and simulator."""
        state = MutuallyExclusiveCallbackGroup()
        services = ReentrantCallbackGroup()
        self.state_node = rclpy.create_node("roloma_planner_state", context=self.context)   # see watching_state
        self.state_executor = None
        self.create_subscription(String, T.mode, self._on_mode, LATCHED, callback_group=state)
        self.terrain = Terrain.flat()               # the simulator's (latched): what the feet stand on
        self.create_subscription(String, T.terrain, self._on_terrain, LATCHED, callback_group=state)
        self.pub_execute = self.create_publisher(WholeBodyTrajectory, T.execute, 10)
        self.create_subscription(String, T.streamer_status, self._on_stream_status, LATCHED, callback_group=state)
        self.sim_time: float | None = None          # [s] the robot's clock, from the simulator's status (10 Hz)
        self.sim_time_wall = 0.0
        self.sim_rtf = None
        self.outcomes: dict[str, dict] = {}         # trajectory id -> what the simulator measured
        self.stream_result: dict = {}
        self.create_subscription(String, T.sim_status, self._on_sim_status, 10, callback_group=state)
        self.create_subscription(String, T.sim_outcome, self._on_sim_outcome, LATCHED_OUTCOMES,
                                 callback_group=state)
        self.pub_outcome = self.create_publisher(String, T.task_outcome, LATCHED_OUTCOMES)
        self.pub_traj = self.create_publisher(JointTrajectory, T.trajectory, LATCHED)
        self.pub_wbt = self.create_publisher(WholeBodyTrajectory, T.whole_body_trajectory, LATCHED)
        self.pub_suf = self.create_publisher(SufProfile,
                                             T.suf, LATCHED)
        self.pub_markers = self.create_publisher(MarkerArray, T.suf_markers, LATCHED)
        self.pub_progress = self.create_publisher(SolverProgress, T.progress, 10)
        self.pub_status = self.create_publisher(String, T.planner_status, LATCHED)
        for task in TASKS:
            self.create_service(TaskRequest, S.task.format(task=task),
                                lambda req, res, t=task: self._on_task(req, res, t), callback_group=services)
        self.create_service(TaskRequest, S.plan, lambda req, res: self._on_task(req, res, None),
                            callback_group=services)
        self.create_service(AnalyzeTrajectory, S.analyze, self._on_analyze, callback_group=services)
        self.hooks: _GoalHooks | None = None        # the running action goal's feedback and cancel
        self.judged: dict[str, dict] = {}           # trajectory id -> the judged outcome of its execution
        self.cli_stop = self.create_client(Trigger, S.stream_stop, callback_group=services)
        self.cli_mode = self.create_client(SetBool, S.set_autonomous, callback_group=services)
        from rclpy.action import ActionServer, CancelResponse

        self.action = ActionServer(self, RunTask, S.run_task, execute_callback=self._on_action,
                                   cancel_callback=lambda _: CancelResponse.ACCEPT, callback_group=services)
        self.create_timer(1.0, self._diagnostics, callback_group=state)

    # ---- state ------------------------------------------------------------------------------------
    def _on_js(self, raw: bytes) -> None:
        self.js, self.js_time = raw, time.monotonic()

    def _on_odom(self, raw: bytes) -> None:
        self.odom, self.odom_time = raw, time.monotonic()

    def _on_mode(self, m: String) -> None:
        self.mode = m.data

    def _on_terrain(self, m: String) -> None:
        """The simulator's terrain; a malformed message is refused (logged), the last good terrain kept."""
        try:
            self.terrain = Terrain.from_json(m.data)
        except ValueError as e:
            self.get_logger().warning(f"ignored a malformed terrain message: {e}")

    def _on_sim_status(self, m: String) -> None:
        try:
            st = json.loads(m.data)
            self.sim_time, self.sim_rtf = float(st["t"]), st.get("real_time_factor")
            self.sim_time_wall = time.monotonic()
        except (ValueError, KeyError, TypeError):
            pass

    def _on_sim_outcome(self, m: String) -> None:
        try:
            res = json.loads(m.data)
            self.outcomes[str(res["trajectory_id"])] = res
        except (ValueError, KeyError, TypeError):
            self.get_logger().warn(f"unreadable simulator outcome: {m.data[:200]}")

    def _status(self, state: str, **kw) -> None:
        if self.closing:                # a watcher thread finishing while the node shuts down
            return
        # boot: this process's id, so a client sees a restarted planner (its request will never be answered)
        self.pub_status.publish(String(data=json.dumps({"state": state, "boot": self.boot, **kw}, default=str)))
        self.last_status = {"state": state, **kw}

    def _diagnostics(self) -> None:
        st = self.last_status
        o = st.get("outcome") or {}
        level = "warn" if o and not o.get("done") else "ok"
        msg = st.get("state", "") + (f"; last task {'done' if o.get('done') else 'NOT done'}" if o else "")
        self.publish_diagnostics("planner", level, msg, {
            "state": st.get("state"), "task": st.get("task", ""), "last": st.get("last", ""),
            "last_task_done": o.get("done", ""), "sim_time_s": self.sim_time, "sim_real_time_factor": self.sim_rtf})

    @contextlib.contextmanager
    def watching_state(self, prop: str = ""):
        """Subscribe to the robot state (joint states, odometry: 400 Hz) and the mocap pose of `prop` for the
        duration of the block only; `_pump(s)` delivers their messages. Idle, the planner then costs no
        CPU (subscribed all the time, rclpy's executor spent ~0.8 of a core on these callbacks, time the
        400 Hz streamer and the simulator need). The subscriptions live on a second node that only the
        calling thread spins: created, spun and destroyed in one thread, never under the main executor."""
        T = self.cfg.topics
        node = self.state_node
        self.js = self.odom = None
        self.mocap = {}
        subs = [node.create_subscription(JointState, T.joint_states, self._on_js, 1, raw=True),  # read lazily
                node.create_subscription(Odometry, T.odom, self._on_odom, 1, raw=True)]
        if prop:
            subs.append(node.create_subscription(PoseStamped, T.mocap.format(prop=prop),
                                                 lambda m, p=prop: self.mocap.__setitem__(p, m), 1))
        self.state_executor = SingleThreadedExecutor(context=self.context)
        self.state_executor.add_node(node)
        try:
            yield
        finally:
            self.state_executor.remove_node(node)
            self.state_executor.shutdown()
            self.state_executor = None
            for sub in subs:
                node.destroy_subscription(sub)

    def _pump(self, seconds: float, until=lambda: False) -> None:
        """Deliver state messages for up to `seconds` (inside `watching_state`), or until `until()`."""
        deadline = time.monotonic() + seconds
        while not until() and time.monotonic() < deadline:
            self.state_executor.spin_once(timeout_sec=min(0.01, max(deadline - time.monotonic(), 0.0)))

    def destroy_node(self):
        self.state_node.destroy_node()
        return super().destroy_node()

    def current_state(self) -> tuple[np.ndarray, float, float]:
        """(q (25, Pinocchio), max |v|, sim time [s] of the joint states) from the latest joint states and
        odometry (inside `watching_state`; waits up to `state_first_timeout` for the first messages: a new
        subscription's discovery takes seconds on a busy host); PlanningError if missing or stale (older than
        `state_timeout`)."""
        timeout = float(self.pcfg.state_timeout)
        self._pump(float(self.pcfg.state_first_timeout), until=lambda: self.js is not None and self.odom is not None)
        now = time.monotonic()
        if self.js is None or self.odom is None or now - self.js_time > timeout or now - self.odom_time > timeout:
            raise PlanningError("no current robot state (joint states / odometry missing or stale)")
        from rclpy.serialization import deserialize_message

        js = deserialize_message(self.js, JointState)
        odom = deserialize_message(self.odom, Odometry)
        idx = {n: i for i, n in enumerate(js.name)}
        missing = [n for n in self.robot.joint_names if n not in idx]
        if missing:
            raise PlanningError(f"joint states lack {missing}")
        qj = np.array([js.position[idx[n]] for n in self.robot.joint_names])
        vj = np.array([js.velocity[idx[n]] if len(js.velocity) > idx[n] else 0.0 for n in self.robot.joint_names])
        p, o = odom.pose.pose.position, odom.pose.pose.orientation
        tw = odom.twist.twist
        q = np.concatenate([[p.x, p.y, p.z], [o.x, o.y, o.z, o.w], qj])
        speed = float(np.max(np.abs(np.concatenate([vj, [tw.linear.x, tw.linear.y, tw.linear.z,
                                                         tw.angular.x, tw.angular.y, tw.angular.z]]))))
        return q, speed, time_from_msg(js.header.stamp)

    # ---- services -----------------------------------------------------------------------------------
    def _on_task(self, req, res, task: str | None):
        result, _ = self._run(req, task)
        return task_result_to_msg(result, res)

    def _reject(self, reason: str) -> tuple[TaskResult, None]:
        self.get_logger().warn(f"request rejected: {reason}")
        return TaskResult(False, reason), None

    def _run(self, req, task: str | None, hooks: "_GoalHooks | None" = None) -> tuple[TaskResult, Trajectory | None]:
        """Validate, plan and, if asked, start executing a request (a TaskRequest or a RunTask goal):
        (the result, the trajectory being executed or None). `hooks`: an action goal's feedback and cancel."""
        try:
            request = task_request_from_msg(req, task)
        except ValueError as e:
            return self._reject(str(e))
        if not request.task:
            return self._reject("no task named in the request")
        if request.task not in TASKS:
            return self._reject(f"unknown task '{request.task}' (available: {', '.join(sorted(TASKS))})")
        reason = request.validate()
        if reason:
            return self._reject(reason)
        with self.lock:
            if self.busy:
                return self._reject(f"busy: another motion is {self.busy}")
            self.busy = "planning"
            self.hooks = hooks
        self._status("preparing", task=request.task)      # start state, rest, targets (sim time)
        try:
            result, traj = self._plan(request)
        except Exception as e:          # never let a bad request take the node down (a bug: inputs are validated)
            import traceback

            self.get_logger().error(f"unexpected error while planning: {e!r}\n{traceback.format_exc()}")
            result, traj = TaskResult(False, f"unexpected error (logged; the planner keeps serving): "
                                             f"{type(e).__name__}: {e}"), None
        if hooks is not None and hooks.cancelled() and result.success:
            result.success, result.reason = False, "cancelled before execution"
        elif hooks is not None and hooks.cancelled():
            result.reason = f"cancelled while planning ({result.reason})"
        if not result.success or not request.execute:
            self._idle(result.reason or "planned")
            return result, None
        ok, why = self._start_execution(request.task, traj)
        if not ok:
            result.success, result.reason = False, f"planned but not executed: {why}"
            self._idle(result.reason)
            return result, None
        return result, traj

    def _idle(self, last: str) -> None:
        with self.lock:
            self.busy, self.hooks = "", None
        self._status("idle", last=last)

    # ---- the action: feedback, cancel in every phase ---------------------------------------------
    def _on_action(self, goal_handle):
        """A RunTask goal: plan with feedback (IPOPT's iterations), execute with progress, and the judged
        outcome in the result. Cancel stops IPOPT through its intermediate callback, or stops the stream
        and returns the robot to teleop (standing)."""
        hooks = _GoalHooks(goal_handle)
        hooks.feedback("preparing")
        result, traj = self._run(goal_handle.request, None, hooks)
        outcome = self._follow_execution(traj, hooks) if traj is not None else None
        if outcome is not None:
            if hooks.cancelled():
                result.success, result.reason = False, "cancelled while executing: the robot was stopped"
            elif not outcome.get("done"):
                result.success, result.reason = False, "; ".join(outcome.get("why_not") or ["not done"])
        res = task_result_to_msg(result, RunTask.Result())
        res.outcome_json = json.dumps(outcome, default=str) if outcome is not None else ""
        hooks.feedback("done")
        if hooks.cancelled():
            goal_handle.canceled()
        elif result.success:
            goal_handle.succeed()
        else:
            goal_handle.abort()
        return res

    def _follow_execution(self, traj: Trajectory, hooks: "_GoalHooks") -> dict | None:
        """Feedback while the trajectory plays (fraction of its duration in sim time); on cancel, stop the
        stream and switch to teleop. Returns the judged outcome (None if the node is closing)."""
        tid = traj.meta.get("trajectory_id", "")
        t0 = self.sim_time
        stopped = False
        while tid not in self.judged and not self.closing:
            if hooks.cancelled() and not stopped:
                hooks.feedback("stopping")
                self.cli_stop.call_async(Trigger.Request())
                self.cli_mode.call_async(SetBool.Request(data=False))     # teleop: the gait stands the robot
                stopped = True
            elif not stopped and t0 is not None and self.sim_time is not None:
                hooks.feedback("executing", progress=min(1.0, max(0.0, (self.sim_time - t0) / traj.duration)))
            time.sleep(0.1)
        return self.judged.get(tid)

    def _plan(self, request) -> tuple[TaskResult, Trajectory | None]:
        with self.watching_state(self.pcfg.mocap_props.get(request.task, "")):
            prepared = self._prepare(request)
        if isinstance(prepared, TaskResult):
            return prepared, None
        return self._solve_and_publish(request, *prepared)

    def _prepare(self, request):
        """Start state, target and solve parameters of `request`, or a failed TaskResult."""
        try:
            q0, speed, t_sim = self.current_state()
            # wait in simulated time (the joint states' stamps) for the robot to come to rest, e.g. the arm
            # still parking after the last task; the wall-clock bound only guards against a frozen simulator
            sim_deadline = t_sim + self.pcfg.rest_timeout
            wall_deadline = time.monotonic() + 20.0 * self.pcfg.rest_timeout
            while speed > float(self.pcfg.max_start_speed) and t_sim < sim_deadline \
                    and time.monotonic() < wall_deadline:
                if self.hooks is not None and self.hooks.cancelled():
                    raise PlanningError("cancelled while waiting for the robot to come to rest")
                self._pump(0.05)
                q0, speed, t_sim = self.current_state()
            if speed > float(self.pcfg.max_start_speed):
                raise PlanningError(f"the robot is moving ({speed:.2f} > {self.pcfg.max_start_speed} m/s or "
                                    "rad/s): plan from rest")
            target = request.target
            if target is None:
                prop = self.pcfg.mocap_props.get(request.task, "")
                if prop:
                    self._pump(float(self.pcfg.state_first_timeout), until=lambda: prop in self.mocap)
                    m = self.mocap.get(prop)
                    if m is None:
                        raise PlanningError(f"no target pose in the request and no motion-capture pose of "
                                            f"'{prop}' received")
                    o = m.pose.orientation
                    target = Pose([m.pose.position.x, m.pose.position.y, m.pose.position.z], [o.x, o.y, o.z, o.w])
            params = dict(request.params)
            solver_options = check_solver_options(params.pop("solver_options", None))
            # every request is bounded in wall time: IPOPT stops at the limit (a request may ask for less)
            limit = float(self.pcfg.solve_time_limit_s)
            solver_options["max_wall_time"] = min(float(solver_options.get("max_wall_time", limit)), limit)
            if request.duration > 0:
                params["duration"] = request.duration
            rate = request.rate_hz if request.rate_hz > 0 else float(self.pcfg.default_rate_hz)
            if rate > 0:
                params["rate_hz"] = rate
        except (PlanningError, ValueError) as e:
            return TaskResult(False, str(e))
        return q0, target, params, solver_options

    def _solve_and_publish(self, request, q0, target, params, solver_options):
        """Solve on the worker thread; on success publish the plan (trajectory, SUF) and return it."""
        self._status("planning", task=request.task)
        t0 = time.perf_counter()
        fut: Future = self.worker.submit(self._solve, request, q0, target, params, solver_options)
        try:
            res = fut.result()
        except (PlanningError, ValueError) as e:
            return TaskResult(False, str(e), solve_time_s=time.perf_counter() - t0), None
        if not res.success:
            return TaskResult(False, res.reason, solve_time_s=res.solve_time_s, iterations=res.iterations), None
        traj = res.trajectory
        tid = uuid.uuid4().hex[:8]
        traj.meta["trajectory_id"] = tid
        prof = self._publish_plan(traj, tid)
        self.last = traj
        return TaskResult(True, "", tid, res.solve_time_s, res.iterations, prof.suf_min, prof.suf_mean, traj.duration,
                          prof.suf_exact_min, prof.suf_exact_mean, res.stats.get("source", "solve")), traj

    def _solve(self, request, q0, target, params, solver_options=None):
        every = self.pcfg.progress_every
        t_start = time.perf_counter()

        limit_mb = float(self.pcfg.solve_memory_limit_mb)
        guard = {"rss_mb": 0.0}

        hooks = self.hooks

        def progress(it, f, viol, elapsed):
            guard["rss_mb"] = rss_mb()
            if guard["rss_mb"] > limit_mb:           # the memory guard: stop this solve, keep the node
                return True
            if hooks is not None:
                if hooks.cancelled():                # the goal was cancelled: IPOPT stops (User_Requested_Stop)
                    return True
                hooks.feedback("solving", iteration=it, objective=f, constraint_violation=viol)
            if it % every == 0:
                m = SolverProgress(task=request.task, objective=request.objective, iteration=it, objective_value=f,
                                   constraint_violation=viol, elapsed_s=time.perf_counter() - t_start,
                                   status="running")
                m.header.stamp = self.get_clock().now().to_msg()
                self.pub_progress.publish(m)

        # the library's entries stand on flat ground: a robot elsewhere (a ramp) is planned, not served
        on_flat = bool(np.all(self.terrain.under_feet(self.robot.foot_positions(q0))[1][:, 2] > 1.0 - 1e-9))
        if self.pcfg.library and request.objective in ("baseline", "robust") and on_flat:
            res = self._from_library(request, q0, target, params, progress, solver_options)
        else:
            res = plan(request.task, q_start=q0, target=target, params=params, objective=request.objective,
                       robot=self.robot, progress=progress, solver_options=solver_options, terrain=self.terrain)
            res.stats["source"] = "solve"
        if guard["rss_mb"] > limit_mb:
            res.success = False
            res.reason = (f"memory limit: the planner reached {guard['rss_mb']:.0f} MiB (limit {limit_mb:.0f} MiB, "
                          "planner.solve_memory_limit_mb); the solve was stopped")
        elif not res.success and "Maximum_WallTime" in str(res.status):
            res.reason = (f"time limit: the solve was stopped after {self.pcfg.solve_time_limit_s} s of wall time "
                          "(planner.solve_time_limit_s, or the request's max_wall_time)")
        done = SolverProgress(task=request.task, objective=request.objective, iteration=res.iterations,
                              elapsed_s=time.perf_counter() - t_start,
                              status="solved" if res.success else f"failed: {res.reason}")
        done.header.stamp = self.get_clock().now().to_msg()
        self.pub_progress.publish(done)
        return res

    def _from_library(self, request, q0, target, params, progress, solver_options):
        """A SolveResult served from the behaviour library (planner.library), or solved warm-started from its
        nearest entry, or cold; `stats["source"]` says which."""
        from roloma_planner.library.lookup import serve
        from roloma_planner.library.store import open_existing

        try:
            lib = open_existing(self.pcfg.library)
        except ValueError as e:
            raise PlanningError(f"planner.library: {e}") from None
        with lib:
            served = serve(lib, request.task, q0, target, params, request.objective, robot=self.robot,
                           progress=progress, solver_options=solver_options)
        self.get_logger().info(f"{request.task}: {served.source}" +
                               (f" ({served.why_not_served})" if served.why_not_served else ""))
        return served.result

    def _publish_plan(self, traj: Trajectory, tid: str) -> SufProfileData:
        """Latched JointTrajectory, SUF profile (the paper's and the exact) and SUF spheres (exact);
        returns the profile (empty where the analysis failed)."""
        from roloma_planner.nlp.robustness import suf_profile
        from roloma_planner.nlp.verify import frame_positions

        jt = joint_trajectory_to_msg(traj, self.robot.joint_names, self.get_clock().now().to_msg())
        self.pub_traj.publish(jt)
        try:
            s = suf_profile(self.robot, traj)
            suf_exact = plan_exact_suf(self.robot, traj)    # the planner's own measurement where it made one
        except Exception as e:     # analysis must not stop execution of a valid plan
            self.get_logger().warn(f"SUF analysis failed: {e!r}")
            self.pub_wbt.publish(trajectory_to_msg(traj, tid, time.time()))
            return SufProfileData(np.zeros(0), np.zeros(0))
        prof = s.to_profile(tid)
        prof.suf_exact = suf_exact
        self.pub_suf.publish(suf_profile_to_msg(prof, time.time()))
        ee = frame_positions(self.robot, traj, self.robot.ee_frame)
        ma = suf_markers_to_msg(ee, suf_exact, max(1, len(traj.t) // 20))
        self.pub_markers.publish(ma)
        traj.meta["suf"] = s.suf.tolist()
        traj.meta["suf_exact"] = suf_exact.tolist()
        self.pub_wbt.publish(trajectory_to_msg(traj, tid, time.time()))
        return prof

    def _on_analyze(self, req, res):
        from roloma_planner.nlp.robustness import leg_fault_profiles, suf_profile

        try:
            check_string("trajectory_path", req.trajectory_path, "max_path_chars")
            check_string("frame", req.frame)
            traj = load_trajectory_checked(req.trajectory_path, self.robot) if req.trajectory_path else self.last
            if traj is None:
                raise ValidationError("trajectory_path: empty, and no trajectory planned yet")
            frame = req.frame or None
            if frame is not None:
                try:
                    self.robot.frame_id(frame)
                except ValueError as e:
                    raise ValidationError(f"frame: {e}") from None
            if req.legs:
                s = leg_fault_profiles(self.robot, traj, frame).full
            else:
                s = suf_profile(self.robot, traj, frame)
            res.profile = suf_profile_to_msg(s.to_profile(traj.meta.get("trajectory_id", "")), time.time())
            res.success = True
        except (ValueError, OSError) as e:
            res.success, res.reason = False, str(e)
        return res

    # ---- execution -----------------------------------------------------------------------------------
    def _start_execution(self, task: str, traj: Trajectory) -> tuple[bool, str]:
        """Hand the trajectory to the streamer process (it switches to autonomous mode right before the
        first sample); busy until the simulator has reported what the robot did."""
        tid = traj.meta.get("trajectory_id", "")
        self.stream_refused = ""
        self.stream_result = {}
        with self.lock:
            self.busy = "executing"
            self.executing = tid
        self.stream_started.clear()
        self.stream_done.clear()
        self.pub_execute.publish(trajectory_to_msg(traj, tid, time.time()))
        if not self.stream_started.wait(15.0) or self.stream_refused:
            with self.lock:
                self.busy, self.executing = "", ""
            return False, self.stream_refused or "the reference streamer did not start"
        self._status("executing", task=task, trajectory_id=tid)
        threading.Thread(target=self._watch_execution, args=(task, tid, traj), daemon=True).start()
        return True, ""

    def _on_stream_status(self, m: String) -> None:
        st = json.loads(m.data)
        if st.get("trajectory_id") and st["trajectory_id"] == self.executing:
            if st["state"] == "streaming":
                self.stream_started.set()
            elif st["state"] == "refused":
                self.stream_refused = st.get("reason", "refused")
                self.stream_started.set()
            elif st["state"] in ("done", "aborted"):
                self.stream_result = st
                self.stream_done.set()
                self.get_logger().info(f"stream {st['state']}: {st}")

    def _watch_execution(self, task: str, tid: str, traj: Trajectory) -> None:
        """Busy until the simulator reports the task's end; then judge what the robot did against the plan
        (`roloma_planner.execution.judge`) and publish it (/roloma/task_outcome, and in the status). Waits in
        simulated time: `execution_timeout` s of sim time after the trajectory's end."""
        from roloma_planner.execution import ExecutionSpec, judge

        t0 = self.sim_time if self.sim_time is not None else 0.0
        sim_deadline = t0 + traj.duration + float(self.pcfg.execution_timeout)
        while (measured := self.outcomes.get(tid)) is None:
            if self.sim_time is not None and self.sim_time > sim_deadline:
                measured = {"trajectory_id": tid, "outcome": "failed", "reason": "no outcome from the simulator "
                            f"{self.pcfg.execution_timeout} s (sim) after the trajectory's end"}
                break
            if time.monotonic() - self.sim_time_wall > SIM_SILENT_S and self.stream_done.is_set():
                measured = {"trajectory_id": tid, "outcome": "failed",
                            "reason": f"the simulator went silent for {SIM_SILENT_S:.0f} s"}
                break
            if self.closing:
                return
            time.sleep(0.02)
        outcome = judge(ExecutionSpec.from_meta(traj.meta), measured)
        outcome.update(task=task, stream={k: self.stream_result.get(k) for k in
                                          ("state", "samples", "late_samples", "lead_min_s", "reason")})
        deadline = time.monotonic() + 5.0
        while self.mode == "autonomous" and time.monotonic() < deadline:
            time.sleep(0.02)
        if not self.closing:
            self.pub_outcome.publish(String(data=json.dumps(outcome, default=str)))
        if outcome["done"]:         # (rclpy: one severity per call site)
            self.get_logger().info(f"{task} {tid}: done")
        else:
            self.get_logger().warning(f"{task} {tid}: NOT done: {'; '.join(outcome['why_not'])}")
        self.judged[tid] = outcome
        with self.lock:
            self.busy, self.executing, self.hooks = "", "", None
        self._status("idle", last=f"executed {tid}", outcome=outcome)

    def shutdown(self) -> None:
        self.closing = True
        self.worker.shutdown(wait=False, cancel_futures=True)


class _GoalHooks:
    """An action goal's side of a request: `feedback(phase, **fields)` (at most 10 per second, every phase
    change) and `cancelled()`."""

    def __init__(self, goal_handle):
        self.goal = goal_handle
        self.t0 = time.monotonic()
        self._last = (None, 0.0)

    def cancelled(self) -> bool:
        return bool(self.goal.is_cancel_requested)

    def feedback(self, phase: str, **fields) -> None:
        now = time.monotonic()
        if phase == self._last[0] and now - self._last[1] < 0.1:
            return
        self._last = (phase, now)
        fb = RunTask.Feedback(phase=phase, elapsed_s=now - self.t0)
        for k, v in fields.items():
            setattr(fb, k, type(getattr(fb, k))(v))
        self.goal.publish_feedback(fb)


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.system.processes import background

    from roloma_planner.ros.runtime import PooledExecutor, run_node

    # solves yield to the simulator, streamer and recorder: SCHED_BATCH at nice 19 (measured: the simulator held
    # 0.93x real time during NLP 3 solves at nice 0, see `roloma bench pace`)
    print(f"[planner] scheduling: {background('batch', batch_nice=19)}", flush=True)
    # its DDS threads at SCHED_FIFO 1 like every reader's: a batch-priority receive thread starved while
    # holding its shared-memory port blocked the streamer's sends to it
    return run_node(PlannerNode, argv, executor=lambda: PooledExecutor(num_threads=4),
                    on_stop=lambda n: n.shutdown(), realtime_dds=True)

if __name__ == "__main__":
    raise SystemExit(main())
