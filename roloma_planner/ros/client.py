"""Operator tools: `roloma call TASK` (the `ros2 service call` equivalent) and `roloma joy`."""
from __future__ import annotations

import contextlib
import json
import math
import sys
import time

from roloma_planner.operator import DEFAULT_GAINS, DEFAULT_LIMITS, pose_error, stick_command
from roloma_planner.ros.settings import load_system_settings
from roloma_sim.control.settings import load_controller_settings
from roloma_planner.system.processes import isolated_ros_env

WALK_WALL_GUARD = 20.0   # walk_to's wall-clock guard: this many times its simulated time limit (a host at 0.05x)


def init_context(domain: int | None):
    """(rclpy, an initialised Context) on `domain` (default: the system's, `system_domain()`)."""
    import rclpy

    from roloma_planner.ros.launch import system_domain

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=system_domain() if domain is None else domain)
    return rclpy, ctx


PLANNER_GONE_S = 5.0     # [s] the task service absent this long while waiting for its answer: planner died


def call_task(task: str, target=None, objective: str = "baseline", execute: bool = True, duration: float = 0.0,
              rate_hz: float = 0.0, params: dict | None = None, wait: bool = False, timeout: float = 600.0,
              domain: int | None = None) -> dict:
    """Call /roloma/<task>; with `wait`, also wait until the robot has done the motion and the planner has
    judged what it did (/roloma/task_outcome, measured in the simulator). Returns the response as a dict,
    plus when waiting `outcome` (done, why_not, prop motion achieved vs planned, grasp, fall, tracking
    error) and `executed` (= the task was done)."""
    from roloma_msgs.srv import TaskRequest as Srv

    from roloma_planner.requests import TaskRequest

    with _client_node(domain) as (node, ex, cfg):
        watch = _PlannerWatch(node, cfg)
        client = node.create_client(Srv, cfg.services.task.format(task=task))
        if not client.wait_for_service(timeout_sec=30.0):
            return {"success": False, "reason": f"service for task '{task}' not available (is the system running?)"}
        req = TaskRequest(task, target, duration, rate_hz, objective, execute, params or {})
        t_wait = time.monotonic() + 2.0             # the latched status tells which planner answers
        while not watch.boots and time.monotonic() < t_wait:
            ex.spin_once(timeout_sec=0.05)
        res, deadline = _await_response(ex, client, req, timeout, watch)
        if wait and res["success"] and execute:
            _await_outcome(ex, client, res, deadline, timeout, watch)
        return res


@contextlib.contextmanager
def _client_node(domain: int | None):
    """(node, executor, system settings) of an operator tool on `domain`, local discovery; shut down after."""
    import os

    os.environ.update({k: v for k, v in isolated_ros_env(0).items() if k == "ROS_AUTOMATIC_DISCOVERY_RANGE"})
    rclpy, ctx = init_context(domain)
    from rclpy.executors import SingleThreadedExecutor

    node = rclpy.create_node("roloma_call", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex, load_system_settings()
    finally:
        ex.shutdown()
        node.destroy_node()
        ctx.try_shutdown()


CANCEL_WAIT_S = 60.0     # [s] after Ctrl-C: wait this long for the planner to confirm the cancel


def run_task(task: str, target=None, objective: str = "baseline", execute: bool = True, duration: float = 0.0,
             rate_hz: float = 0.0, params: dict | None = None, timeout: float = 600.0, domain: int | None = None,
             on_feedback=None, cancel=None) -> dict:
    """The RunTask action (`roloma call`): plan, and execute if asked, with feedback (`on_feedback(fb)`
    for each roloma_msgs/action/RunTask feedback) until the result. Returns the result as a dict, with
    `outcome` (the judged task outcome when executed) and `executed`; Ctrl-C (KeyboardInterrupt), or
    `cancel` (a threading.Event) set, cancels the goal, waits for the planner to stop the solve or the
    robot, and returns with `cancelled` True."""
    from rclpy.action import ActionClient
    from roloma_msgs.action import RunTask

    from roloma_msgs_py.convert import task_request_to_msg
    from roloma_planner.requests import TaskRequest

    with _client_node(domain) as (node, ex, cfg):
        client = ActionClient(node, RunTask, cfg.services.run_task)
        if not client.wait_for_server(timeout_sec=30.0):
            return {"success": False, "reason": f"action {cfg.services.run_task} not available (is the system running?)"}
        req = task_request_to_msg(TaskRequest(task, target, duration, rate_hz, objective, execute, params or {}))
        goal = RunTask.Goal()
        for name in RunTask.Goal.get_fields_and_field_types():
            setattr(goal, name, getattr(req, name))
        return _follow_goal(ex, client, goal, timeout, on_feedback, cancel)


def _follow_goal(ex, client, goal, timeout: float, on_feedback, cancel=None) -> dict:
    """Send `goal` and spin until its result (or `timeout` [s]); on Ctrl-C cancel it and wait (at most
    CANCEL_WAIT_S) for the result, which then tells what the planner stopped."""
    fb = (lambda m: on_feedback(m.feedback)) if on_feedback is not None else None
    future = client.send_goal_async(goal, feedback_callback=fb)
    deadline = time.monotonic() + timeout
    handle, cancelled = None, False
    while True:
        try:
            while not future.done() and time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.1)
                if cancel is not None and cancel.is_set() and handle is not None and not cancelled:
                    raise KeyboardInterrupt          # (handled below: the same path as Ctrl-C)
            if not future.done():
                return {"success": False, "reason": f"no answer within {timeout:g} s", "cancelled": cancelled}
            if handle is not None:
                return _result_dict(future.result().result, cancelled)
            handle = future.result()
            if not handle.accepted:
                return {"success": False, "reason": "the planner refused the goal", "cancelled": False}
            future = handle.get_result_async()
        except KeyboardInterrupt:
            if handle is None or cancelled:
                raise
            cancelled, timeout = True, CANCEL_WAIT_S
            handle.cancel_goal_async()
            deadline = time.monotonic() + CANCEL_WAIT_S


def _result_dict(r, cancelled: bool) -> dict:
    """A RunTask result as the dict `call_task` returns (plus `cancelled`)."""
    out = {k: getattr(r, k) for k in r.get_fields_and_field_types() if k != "outcome_json"}
    out["outcome"] = json.loads(r.outcome_json) if r.outcome_json else None
    out["executed"] = bool(out["outcome"] and out["outcome"].get("done"))
    out["cancelled"] = cancelled
    return out


class _PlannerWatch:
    """What `call_task` hears from the planner: its process ids (`boots`, from its latched status) and the
    task outcomes (by trajectory id); `planner_gone` tells when it will never answer."""

    def __init__(self, node, cfg):
        from std_msgs.msg import String

        from roloma_planner.ros.qos import LATCHED, LATCHED_OUTCOMES

        self.outcomes: dict = {}
        self.boots: list[str] = []             # the planner process ids seen on its latched status
        self._gone_since: float | None = None
        node.create_subscription(String, cfg.topics.task_outcome, self._on_outcome,
                                 LATCHED_OUTCOMES)
        node.create_subscription(String, cfg.topics.planner_status, self._on_status,
                                 LATCHED)

    def _on_outcome(self, m) -> None:
        try:
            o = json.loads(m.data)
            self.outcomes[o["trajectory_id"]] = o
        except (ValueError, KeyError, TypeError):
            pass

    def _on_status(self, m) -> None:
        try:
            b = json.loads(m.data).get("boot")
        except (ValueError, AttributeError):
            return
        if b and (not self.boots or self.boots[-1] != b):
            self.boots.append(b)

    def planner_gone(self, client) -> str:
        """Why the planner will never answer ("" while it may): it restarted, or its service is gone."""
        if len(self.boots) > 1:
            return "the planner went away (it was restarted) before it answered"
        self._gone_since = None if client.service_is_ready() else (self._gone_since or time.monotonic())
        if self._gone_since is not None and time.monotonic() - self._gone_since > PLANNER_GONE_S:
            return (f"the planner went away (no {client.service_name} service for {PLANNER_GONE_S:.0f} s) "
                    "before it answered")
        return ""


def _await_response(ex, client, req, timeout: float, watch: _PlannerWatch) -> tuple[dict, float]:
    """Send `req` and spin until the answer, `timeout` [s] or the planner is gone: (the response as a
    dict, or a failure with its reason; the wall-clock deadline [monotonic s])."""
    from roloma_msgs_py.convert import task_request_to_msg, task_result_from_msg

    fut = client.call_async(task_request_to_msg(req))
    deadline = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.1)
        why = watch.planner_gone(client)
        if why:
            return {"success": False, "reason": why}, deadline
    if not fut.done():
        return {"success": False, "reason": f"no response within {timeout} s"}, deadline
    return task_result_from_msg(fut.result()).__dict__, deadline


def _await_outcome(ex, client, res: dict, deadline: float, timeout: float, watch: _PlannerWatch) -> None:
    """Wait for the outcome of the executed trajectory; sets `res["outcome"]` and `res["executed"]`."""
    # the planner answers every execution with an outcome (it waits in simulated time); this wall
    # bound only covers a planner that died
    tid = res["trajectory_id"]
    why = ""
    while tid not in watch.outcomes and time.monotonic() < deadline and not why:
        ex.spin_once(timeout_sec=0.05)
        why = watch.planner_gone(client)
    o = watch.outcomes.get(tid)
    res["outcome"] = o if o is not None else {
        "done": False, "why_not": [f"no outcome received: {why or f'none within {timeout} s'}"]}
    res["executed"] = bool(res["outcome"].get("done"))


def parse_joy_script(script: str, axes_cfg: dict | None = None) -> list[tuple[dict, float]]:
    """'vx=0.5,yaw_rate=0:2.0;vx=0:1' -> [({axis: value}, seconds), ...]; UsageError if malformed."""
    from roloma_planner.cli.args import UsageError

    axes_cfg = axes_cfg if axes_cfg is not None else load_controller_settings().joystick.axes
    steps = []
    for step in script.split(";"):
        vals, sep, secs = step.partition(":")
        try:
            seconds = float(secs) if sep else 1.0
            values = {}
            for kv in filter(None, vals.split(",")):
                name, eq, val = kv.partition("=")
                if not eq:
                    raise ValueError(kv)
                values[name.strip()] = float(val)
        except ValueError:
            raise UsageError(f"--script step '{step}': expected axis=value[,axis=value...]:seconds, "
                             "e.g. 'vx=0.5:3;yaw_rate=0.5:2'") from None
        unknown = [n for n in values if n not in axes_cfg]
        if unknown:
            raise UsageError(f"--script: unknown joystick axis {unknown} (known: {', '.join(axes_cfg)})")
        if not (seconds > 0 and seconds < 3600):
            raise UsageError(f"--script step '{step}': seconds must be in (0, 3600)")
        steps.append((values, seconds))
    return steps


def joy(script: str | None, rate_hz: float = 20.0, domain: int | None = None) -> int:
    """Publish sensor_msgs/Joy. `script`: 'vx=0.5,yaw=0:2.0;vx=0:1' — axis values (-1..1, names from
    config/controller.yaml joystick.axes) held for the given seconds. Without a script, read keys from
    stdin: w/s forward/back, a/d left/right, q/e turn, space stop, x quit."""
    rclpy, ctx = init_context(domain)
    from sensor_msgs.msg import Joy

    cfg = load_system_settings()
    axes_cfg = load_controller_settings().joystick.axes
    n_axes = 1 + max(a.axis for a in axes_cfg.values())
    node = rclpy.create_node("roloma_joy", context=ctx)
    pub = node.create_publisher(Joy, cfg.topics.joy, 10)

    def send(values: dict, seconds: float) -> None:
        axes = [0.0] * n_axes
        for name, val in values.items():          # (names checked by parse_joy_script / the key map)
            axes[axes_cfg[name].axis] = max(-1.0, min(1.0, float(val)))
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            m = Joy(axes=axes, buttons=[0] * 4)
            m.header.stamp = node.get_clock().now().to_msg()
            pub.publish(m)
            time.sleep(1.0 / rate_hz)

    try:
        if script:
            for values, seconds in parse_joy_script(script, axes_cfg):
                send(values, seconds)
            send({}, 0.5)
            return 0
        keys = {"w": {"vx": 1.0}, "s": {"vx": -1.0}, "a": {"vy": 1.0}, "d": {"vy": -1.0},
                "q": {"yaw_rate": 1.0}, "e": {"yaw_rate": -1.0}, " ": {}}
        print("keys: w/s forward/back, a/d left/right, q/e turn, space stop, x quit (then Enter)")
        for line in sys.stdin:
            for ch in line.rstrip("\n") or " ":
                if ch == "x":
                    return 0
                send(keys.get(ch, {}), 0.5)
        return 0
    finally:
        node.destroy_node()
        ctx.try_shutdown()


def walk_to(x: float, y: float, yaw: float, *, tolerance=(0.03, math.radians(3.0)), timeout: float = 40.0,
            gains=DEFAULT_GAINS, limits=DEFAULT_LIMITS, face_beyond: float | None = None,
            domain: int | None = None) -> dict:
    """Walk the robot in teleop, as an operator with a velocity stick would (`roloma_planner.operator`), to the world
    pose (x [m], y [m], yaw [rad]) on /cmd_vel, closing the loop on /odom; then stop and let it settle. Returns the
    pose reached, the remaining error, whether it came within `tolerance` (position [m], yaw [rad]) before `timeout`
    [s, simulated], and whether the robot fell (the simulator's status; the walk stops there). Every duration is the
    simulator's (the odometry's stamps), so a slow host walks the same walk, only slower; a wall-clock guard
    (WALK_WALL_GUARD x the simulated limit, at least 60 s) ends a walk whose simulator stopped."""
    from geometry_msgs.msg import Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    from roloma_msgs_py.convert import time_from_msg
    from roloma_planner.model.geometry import quaternion_yaw

    with _client_node(domain) as (node, ex, cfg):
        pose = {"fell": False}

        def on_odom(m: Odometry) -> None:
            p, q = m.pose.pose.position, m.pose.pose.orientation
            pose["now"] = (p.x, p.y, quaternion_yaw(q.x, q.y, q.z, q.w))
            pose["t"] = time_from_msg(m.header.stamp)                           # [s] simulated

        def on_status(m: String) -> None:
            try:
                pose["fell"] = pose["fell"] or bool(json.loads(m.data).get("fell"))
            except (ValueError, AttributeError):
                pass

        node.create_subscription(Odometry, cfg.topics.odom, on_odom, 10)
        node.create_subscription(String, cfg.topics.sim_status, on_status, 10)
        pub = node.create_publisher(Twist, cfg.topics.cmd_vel, 10)
        odom_deadline = time.monotonic() + 10.0
        while "now" not in pose and time.monotonic() < odom_deadline:
            ex.spin_once(timeout_sec=0.05)
        if "now" not in pose:
            return {"reached": False, "why": "no odometry", "pose": None, "error": None}

        def until(duration: float):
            """Simulated seconds from now, each step spinning once; ends after `duration` [s, simulated] (or the
            wall-clock guard)."""
            t_end, wall_end = pose["t"] + duration, time.monotonic() + max(60.0, WALK_WALL_GUARD * duration)
            while pose["t"] < t_end and time.monotonic() < wall_end and not pose["fell"]:
                ex.spin_once(timeout_sec=0.05)
                yield pose["t"]

        inside_since = None
        cmd = Twist()
        for t in until(timeout):
            d, e_yaw = pose_error(pose["now"], (x, y, yaw))
            inside = d < tolerance[0] and e_yaw < tolerance[1]
            inside_since = (t if inside_since is None else inside_since) if inside else None
            if inside_since is not None and t - inside_since > 0.5:
                break
            cmd.linear.x, cmd.linear.y, cmd.angular.z = stick_command(pose["now"], (x, y, yaw), gains, limits,
                                                                      face_beyond)
            pub.publish(cmd)
        for _ in until(1.5):                                  # stop, and let the trot come to a stand
            pub.publish(Twist())
        px, py, pyaw = pose["now"]
        err = (math.hypot(x - px, y - py), abs(math.remainder(yaw - pyaw, 2 * math.pi)))
        reached = err[0] < 2 * tolerance[0] and err[1] < 2 * tolerance[1] and not pose["fell"]
        return {"reached": reached, "pose": [px, py, pyaw], "error": [err[0], err[1]], "fell": pose["fell"],
                "why": "the robot fell" if pose["fell"] else "" if reached else "not reached in time"}
