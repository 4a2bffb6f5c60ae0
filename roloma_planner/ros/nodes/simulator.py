"""ROS 2 simulator node: a thin adapter between ROS topics/services and `roloma_sim.simulator.Simulator`.

Names come from config/system.yaml (`roloma_planner.ros.names`); the ones below are its defaults.

    python -m roloma_planner.ros.nodes.simulator --ros-args -p task:=turn_wheel -p realtime:=true
    roloma sim-node --ros-args --params-file sim.yaml

The physics + controller loop runs in its own thread (paced at real time unless `realtime:=false`);
ROS callbacks only enqueue inputs or take the simulator's lock briefly. All stamps are simulation
time (also published on /clock, so other nodes can run with use_sim_time:=true).

Published (names relative to the node's namespace unless absolute):
  /joint_states            sensor_msgs/JointState   18 joints, position/velocity/effort (applied torque),
                                                    every control tick (400 Hz) or `joint_state_rate_hz`
  /roloma/odom             nav_msgs/Odometry        base pose (frame `world`, child `base`), twist in the
                                                    base frame, at the joint-state rate
  /clock                   rosgraph_msgs/Clock      sim time, `clock_rate_hz` (100 Hz)
  /roloma/mode             std_msgs/String          "teleop" | "autonomous"; latched (transient local)
  /roloma/mocap/<prop>/pose          geometry_msgs/PoseStamped  target frame in `world`
  /roloma/mocap/<prop>/pose_in_base  geometry_msgs/PoseStamped  target frame in `base` (`mocap_rate_hz`)
  /roloma/prop_joints      sensor_msgs/JointState   prop hinge angles (wheel_hinge, lever_hinge, ...)
  /roloma/sim/status       std_msgs/String          JSON: sim time, mode, task, controller status and
                                                    counters (accepted / rejected / refused references,
                                                    last rejection, ignored joystick messages), grasp,
                                                    prop angles, real-time factor: simulated seconds per
                                                    wall second over the last `rtf_window_s` (`status_rate_hz`)
  /robot_description       std_msgs/String          the URDF, latched
  /tf, /tf_static          tf2_msgs/TFMessage       world -> base and every URDF link from the joint states
                                                    (Pinocchio, `roloma_planner.ros.tf_tree`) at `tf_rate_hz`; links behind
                                                    fixed joints once on /tf_static (latched)
  /roloma/sim/events       std_msgs/String          one line per event (rejections, mode changes, grasps)
  /roloma/sim/outcome      std_msgs/String          JSON, latched (last 10): what the robot did in each task,
                                                    measured here (roloma_sim.outcome.TaskMonitor): outcome
                                                    and reason, prop hinge changes, grasp, fall, largest
                                                    tracking error, late samples, sim times
Subscribed:
  /roloma/reference        roloma_msgs/JointReference  400 Hz reference samples (param `reference_topic`);
                                                    invalid ones (NaN, wrong names, ...) are rejected,
                                                    counted and logged; index 0 of a new trajectory in
                                                    teleop starts a task (autonomous)
  /joy                     sensor_msgs/Joy          teleop commands (axis mapping in config/controller.yaml)
  /cmd_vel                 geometry_msgs/Twist      teleop velocity (base frame), clamped to the gait's speeds
  /roloma/mode_request     std_msgs/String          "teleop" | "autonomous" | "abort" | "start[:<task id>]"
                                                    | "grasp[:<prop>]" | "release"
Services (std_srvs):
  /roloma/sim/start_task   Trigger   start a task: autonomous mode
  /roloma/sim/abort        Trigger   abort the running task: teleop
  /roloma/sim/set_autonomous SetBool true: autonomous, false: teleop (aborts a task)
  /roloma/sim/grasp        Trigger   grasp the nearest handle within the grasp tolerance
  /roloma/sim/release      Trigger   release the held handle
"""
from __future__ import annotations

import collections
import json
import math
import os
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry

from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, Joy
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger
from tf2_msgs.msg import TFMessage

from roloma_msgs.msg import JointReference
from roloma_msgs_py.convert import WireTemplate, joint_reference_from_msg, time_to_msg, transforms_to_msg
from roloma_planner.ros.parameters import node_settings
from roloma_planner.ros.qos import LATCHED, LATCHED_OUTCOMES
from roloma_planner.ros.runtime import GuardedNode

from roloma_sim.outcome import TaskMonitor
from roloma_planner.ros.tf_tree import TfTree
from roloma_sim.simulator import Simulator

class SimNode(GuardedNode):
    """The simulator as a ROS node (see the module docstring for the interface)."""

    def __init__(self):
        """ROS parameters: `config` (the system config) and every field of its `simulator` section, with
        the YAML's values as defaults (rates in Hz, 0 = the config's: physics from config/sim.yaml's
        timestep, control from config/controller.yaml, joint states at the control rate; "" topics =
        system.yaml's). real_time_factor and the motion-capture noise change at runtime."""
        super().__init__("roloma_sim", automatically_declare_parameters_from_overrides=False)
        cfg, self.params = node_settings(self, "simulator", self._on_params)
        g = lambda k: getattr(self.params.settings, k)  # noqa: E731
        self.T, self.S = cfg.topics, cfg.services
        task = str(g("task")) or None
        self.sim = Simulator(task=task if g("props") else None,
                             placements=None if g("props") else [],
                             mode=str(g("initial_mode")) or None,
                             physics_rate_hz=float(g("physics_rate_hz")) or None,
                             control_rate_hz=float(g("control_rate_hz")) or None,
                             controller_config=str(g("controller_config")),
                             mocap_noise=(float(g("mocap_noise_position")), float(g("mocap_noise_rotation"))),
                             seed=int(g("seed")), start_pose=self._start_pose(g), layout=str(g("layout")))
        self._init_pacing(g)
        self._init_publishers()
        self._init_inputs(str(g("reference_topic")) or self.T.reference, str(g("joy_topic")) or self.T.joy,
                          str(g("cmd_vel_topic")) or self.T.cmd_vel)
        self._init_wiring()
        sim = self.sim
        self.get_logger().info(
            f"roloma_sim ready: task {task}, props {[i.name for i in sim.prop_infos]}, physics "
            f"{1.0 / sim.dt:.0f} Hz, control {sim.ctrl_config.rate_hz:.0f} Hz, joint states every "
            f"{self.js_every} tick(s), mode {sim.mode}, references on {self.reference_topic}, "
            f"{'real time x' + format(self.rtf, 'g') if self.realtime else 'as fast as possible'}")

    @staticmethod
    def _start_pose(g) -> tuple[float, float, float] | None:
        """(x [m], y [m], yaw [rad]) from start_x / start_y / start_yaw_deg; None at the origin (standing there)."""
        pose = (float(g("start_x")), float(g("start_y")), math.radians(float(g("start_yaw_deg"))))
        return None if pose == (0.0, 0.0, 0.0) else pose

    def _on_params(self, s) -> None:
        """Runtime changes: the pace (real_time_factor) and the motion-capture noise."""
        with self.sim.lock:
            if s.real_time_factor != self.rtf:
                self._wall0, self._sim0 = time.perf_counter(), self.sim.t      # pace from now on
                self._rtf_samples.clear()
            self.rtf = s.real_time_factor
            self.sim.mocap_noise = (s.mocap_noise_position, s.mocap_noise_rotation)

    def _init_pacing(self, g) -> None:
        """Publication periods in control ticks, the real-time pacing and the loop profile."""
        self.realtime = bool(g("realtime"))
        self.rtf = float(g("real_time_factor"))
        ctrl_hz = self.sim.ctrl_config.rate_hz
        js_hz = float(g("joint_state_rate_hz")) or ctrl_hz
        every = lambda hz: max(1, int(round(ctrl_hz / max(float(hz), 1e-3))))  # noqa: E731
        self.js_every = max(1, int(round(ctrl_hz / js_hz)))
        self.mocap_every = every(g("mocap_rate_hz"))
        self.clock_every = every(g("clock_rate_hz"))
        self.status_every = every(g("status_rate_hz"))
        self.tf_every = every(g("tf_rate_hz"))
        self.publish_clock = bool(g("publish_clock"))
        self.rtf_window = float(g("rtf_window_s"))
        self.pace_period = float(g("pace_period_s"))
        self._rtf_samples: collections.deque = collections.deque()     # (wall, sim) at status times
        self._rtf_warned = -math.inf
        t = os.times()
        self.profile = {"wall0": time.perf_counter(), "run_s": 0.0, "run_cpu_s": 0.0, "publish_s": 0.0,
                        "proc0": t.user + t.system}
        self._profile_every = max(1, int(round(self.rtf_window * float(g("status_rate_hz")))))
        self._last_profile: dict = {}
        self._status_count = 0
        self._diag_every = max(1, int(round(float(g("status_rate_hz")))))      # /diagnostics at 1 Hz

    def _init_publishers(self) -> None:
        T, sim = self.T, self.sim
        self.pub_js = self.create_publisher(JointState, T.joint_states, 10)
        self.pub_odom = self.create_publisher(Odometry, T.odom, 10)
        self.pub_clock = self.create_publisher(Clock, T.clock, 10)
        self.pub_mode = self.create_publisher(String, T.mode, LATCHED)
        self.pub_status = self.create_publisher(String, T.sim_status, 10)
        self.pub_events = self.create_publisher(String, T.sim_events, 50)
        self.pub_props = self.create_publisher(JointState, T.prop_joints, 10)
        self.pub_outcome = self.create_publisher(String, T.sim_outcome, LATCHED_OUTCOMES)
        # the robot for Foxglove / RViz: its URDF and transform tree
        self.tf_tree = TfTree(sim.robot)
        self.pub_tf = self.create_publisher(TFMessage, T.tf, QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.pub_tf_static = self.create_publisher(TFMessage, T.tf_static, LATCHED)
        self.pub_description = self.create_publisher(String, T.robot_description, LATCHED)
        self.pub_description.publish(String(data=sim.robot.urdf_path.read_text()))
        self.pub_tf_static.publish(transforms_to_msg(self.tf_tree.static(), time_to_msg(sim.t)))
        self.pub_terrain = self.create_publisher(String, T.terrain, LATCHED)      # static: published once
        self.pub_terrain.publish(String(data=sim.terrain.to_json()))
        self.pub_mocap = {}                      # prop -> ((publisher, its preallocated message) world, base)

        def posed(frame: str) -> PoseStamped:
            m = PoseStamped()
            m.header.frame_id = frame
            return m

        for info in sim.prop_infos:
            self.pub_mocap[info.name] = (
                (self.create_publisher(PoseStamped, T.mocap.format(prop=info.name), 10), posed("world")),
                (self.create_publisher(PoseStamped, T.mocap_in_base.format(prop=info.name), 10), posed("base")))

    def _init_inputs(self, reference_topic: str, joy_topic: str, cmd_vel_topic: str) -> None:
        # The references are taken by the simulation thread itself, before every control tick, from a reader
        # on a node of their own that no executor spins: they never wait for the executor thread, which a
        # simulator running flat out (behind real time) starves of the GIL (measured under load: samples
        # reached the controller after their time). Deep: the streamer sends `stream_lookahead_s` of samples
        # (200 at 0.5 s) in one burst; a KEEP_LAST reader shallower than that drops the oldest silently.
        S = self.S
        self.reference_topic = reference_topic
        self.ref_node = rclpy.create_node("roloma_sim_references", context=self.context)
        self.ref_sub = self.ref_node.create_subscription(
            JointReference, reference_topic, lambda m: None,
            QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE))
        self.sim.pre_tick_hooks.append(self._take_references)
        self.create_subscription(Joy, joy_topic, self._on_joy, 10)
        self.create_subscription(Twist, cmd_vel_topic, self._on_cmd_vel, 10)
        self.cmd_vel_ignored = 0
        self.create_subscription(String, self.T.mode_request, self._on_mode_request, 10)
        self.create_service(Trigger, S.start_task, self._srv_start)
        self.create_service(Trigger, S.abort, self._srv_abort)
        self.create_service(SetBool, S.set_autonomous, self._srv_set_autonomous)
        self.create_service(Trigger, S.grasp, self._srv_grasp)
        self.create_service(Trigger, S.release, self._srv_release)

    def _init_wiring(self) -> None:
        sim = self.sim
        self.monitor = TaskMonitor(sim, on_outcome=self._on_outcome)
        # the 400 Hz state messages go out pre-serialized (WireTemplate): their layout never changes
        js = JointState()
        js.name = list(sim.robot.joint_names)
        nj = len(js.name)
        js.position = js.velocity = js.effort = [0.0] * nj
        self._js_wire = WireTemplate(js, {f: (nj, lambda m, x, f=f: setattr(m, f, x))
                                          for f in ("position", "velocity", "effort")})
        od = Odometry()
        od.header.frame_id = "world"
        od.child_frame_id = "base"

        def put_pose(m, x):
            p, o = m.pose.pose.position, m.pose.pose.orientation
            p.x, p.y, p.z, o.x, o.y, o.z, o.w = x

        def put_twist(m, x):
            tl, ta = m.twist.twist.linear, m.twist.twist.angular
            tl.x, tl.y, tl.z, ta.x, ta.y, ta.z = x

        self._odom_wire = WireTemplate(od, {"pose": (7, put_pose), "twist": (6, put_twist)})
        self._last_mode = None
        self._event_lock = threading.Lock()
        self._events: list[tuple[str, str]] = []
        self._reject_log_t = -math.inf
        self._reject_suppressed = 0
        sim.log_sink = self._on_sim_log
        sim.tick_hooks.append(self.monitor)
        sim.tick_hooks.append(self._on_tick)
        self._running = False
        self.failed = False
        self._thread: threading.Thread | None = None
        self._wall0 = time.perf_counter()
        self._sim0 = 0.0
        self._publish_mode()

    # ---- the simulation thread ---------------------------------------------------------------------------
    def start(self) -> None:
        self._running = True
        self._thread = threading.Thread(target=self._loop, name="roloma_sim_loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _loop(self) -> None:
        sim = self.sim
        self._wall0, self._sim0 = time.perf_counter(), sim.t
        prof = self.profile
        chunk = max(sim.control_dt, self.pace_period)
        try:
            while self._running:
                t0, c0 = time.perf_counter(), time.thread_time()
                # one wake-up per `pace_period_s` (several control ticks: the stamps carry the time, so
                # nothing needs a wake-up per tick), at most `chunk` of sim time per lock hold
                if self.realtime:
                    target = self._sim0 + self.rtf * (t0 - self._wall0)
                    todo = min(max(target - sim.t, sim.control_dt), 4 * chunk)
                else:
                    todo = chunk
                sim.run(todo)
                prof["run_s"] += time.perf_counter() - t0
                prof["run_cpu_s"] += time.thread_time() - c0
                ahead = (sim.t - self._sim0) / self.rtf - (time.perf_counter() - self._wall0) if self.realtime else 0.0
                if ahead > 0:
                    time.sleep(ahead)
                else:
                    # behind (or as fast as possible): still hand the GIL to the executor thread between
                    # chunks, so services (grasp, mode) are answered within a chunk of sim time
                    time.sleep(0)
                    if ahead < -0.5:            # far behind (overloaded machine): do not try to catch up
                        self._wall0 = time.perf_counter() - (sim.t - self._sim0) / self.rtf
        except Exception as e:  # pragma: no cover - reported, and the node exits (status 1)
            import traceback

            if not self.context.ok():     # Ctrl-C shut the context down under the running loop: a clean stop
                return
            self.get_logger().error(f"simulation loop stopped: {type(e).__name__}: {e}\n{traceback.format_exc()}")
            self._running = False
            self.failed = True
            self.context.try_shutdown()

    # ---- per tick (sim thread) ----------------------------------------------------------------------------
    def _on_tick(self, sim: Simulator) -> None:
        t_pub = time.perf_counter()
        try:
            self._publish_tick(sim)
        finally:
            self.profile["publish_s"] += time.perf_counter() - t_pub

    def loop_profile(self) -> dict:
        """Where the simulation thread's time went since the last call (fractions of wall time): stepping
        physics + controller, publishing (inside the steps), and the CPU used by the whole process (DDS and
        executor threads included; 1.0 = one core)."""
        p = self.profile
        now, proc = time.perf_counter(), os.times()
        wall = now - p["wall0"]
        if wall <= 0:
            return {}
        out = {"window_s": round(wall, 2),
               "physics_and_control": round((p["run_s"] - p["publish_s"]) / wall, 3),
               "publishing": round(p["publish_s"] / wall, 3),
               "loop_thread_cpu": round(p["run_cpu_s"] / wall, 3),
               "process_cpu": round((proc.user + proc.system - p["proc0"]) / wall, 3)}
        p.update(wall0=now, run_s=0.0, run_cpu_s=0.0, publish_s=0.0, proc0=proc.user + proc.system)
        return out

    def _publish_tick(self, sim: Simulator) -> None:
        n = sim.ticks
        stamp = time_to_msg(sim.t)
        if n % self.js_every == 0:
            q, v = sim.q_measured, sim.v_measured
            self.pub_js.publish(self._js_wire.wire(stamp, position=q[7:], velocity=v[6:], effort=sim.controller.tau))
            self.pub_odom.publish(self._odom_wire.wire(stamp, pose=q[:7], twist=v[:6]))
        if self.publish_clock and n % self.clock_every == 0:
            self.pub_clock.publish(Clock(clock=stamp))
        if n % self.tf_every == 0:
            self.pub_tf.publish(transforms_to_msg(self.tf_tree.moving(sim.q_measured), stamp))
        if n % self.mocap_every == 0:
            for name, mp in sim.mocap().items():
                for (pub, m), pos, quat in zip(self.pub_mocap[name], (mp.position, mp.base_position),
                                               (mp.quaternion, mp.base_quaternion)):
                    m.header.stamp = stamp
                    m.pose.position.x, m.pose.position.y, m.pose.position.z = (float(x) for x in pos)
                    o = m.pose.orientation
                    o.x, o.y, o.z, o.w = (float(x) for x in quat)
                    pub.publish(m)
            pj = JointState()
            pj.header.stamp = stamp
            angles = sim.prop_angles()
            pj.name = list(angles)
            pj.position = [float(a) for a in angles.values()]
            self.pub_props.publish(pj)
        if sim.mode != self._last_mode:
            self._publish_mode()
        if n % self.status_every == 0:
            self._publish_status()
        self._flush_events()

    def _publish_mode(self) -> None:
        self._last_mode = self.sim.mode
        self.pub_mode.publish(String(data=self.sim.mode))

    def real_time_factor(self) -> float | None:
        """Simulated seconds per wall second over the last `rtf_window_s` (None until 1 s has passed)."""
        w = self._rtf_samples
        now = (time.perf_counter(), self.sim.t)
        w.append(now)
        while len(w) > 2 and now[0] - w[1][0] >= self.rtf_window:
            w.popleft()
        dt = now[0] - w[0][0]
        return (now[1] - w[0][1]) / dt if dt >= 1.0 else None

    def _publish_diagnostics(self, st: dict, rtf: float | None, slow: bool) -> None:
        c = st["controller"]
        level = "error" if st["fell"] else "warn" if (slow or c["late"] or c["missing"]) else "ok"
        msg = ("robot fell" if st["fell"] else f"simulating at {rtf:.2f}x (target {self.rtf:g}x)" if slow
               else f"{c['late']} late samples" if c["late"] else "ok")
        self.publish_diagnostics("simulator", level, msg, {
            "sim_time_s": st["t"], "real_time_factor": rtf, "real_time_factor_target": self.rtf, "mode": st["mode"],
            "task": st["task"], "controller": c["status"], "references_accepted": c["accepted"],
            "references_rejected": c["rejected"], "late_samples": c["late"], "missing_samples": c["missing"],
            "buffered_samples": c["buffered"], "grasp": st["grasp"], "fell": st["fell"]})

    def _on_outcome(self, res: dict) -> None:
        self.pub_outcome.publish(String(data=json.dumps(res)))
        self._on_sim_log("info" if res["outcome"] == "completed" else "warn",
                         f"task {res['trajectory_id']} {res['outcome']}: grasped '{res['grasped']}', fell "
                         f"{res['fell']}, tracking error {res['tracking_error_max_rad']:.3f} rad, "
                         f"{res['late_samples']} late samples, props {json.dumps(res['prop_motion_rad'])}")

    def _publish_status(self) -> None:
        sim = self.sim
        rtf = self.real_time_factor()
        self._status_count += 1
        if self._status_count % self._profile_every == 0:
            self._last_profile = self.loop_profile()
        slow = rtf is not None and self.realtime and rtf < 0.9 * self.rtf      # over the last window
        if slow and time.monotonic() - self._rtf_warned > 10.0:
            self._rtf_warned = time.monotonic()
            self.get_logger().warning(f"slow: simulating at {rtf:.2f}x real time over the last {self.rtf_window:g} s "
                                      f"(target {self.rtf:g}x); motions run in simulated time, so they stay "
                                      f"correct, only slower")
        st = {"t": round(sim.t, 4), "mode": sim.mode, "task": sim.modes.task.task_id if sim.modes.task else "",
              "controller": sim.controller.summary(), "references": dict(sim.counters),
              "modes": sim.modes.summary(), "grasp": sim.grasps.active or "",
              "props": {k: round(v, 5) for k, v in sim.prop_angles().items()}, "fell": sim.fell,
              "real_time_factor": round(rtf, 3) if rtf is not None else None,
              "real_time_factor_target": self.rtf if self.realtime else None, "loop": self._last_profile}
        self.pub_status.publish(String(data=json.dumps(st)))
        if self._status_count % self._diag_every == 0:
            self._publish_diagnostics(st, rtf, slow)

    def _on_sim_log(self, level: str, msg: str) -> None:
        with self._event_lock:
            self._events.append((level, msg))

    def _flush_events(self) -> None:
        with self._event_lock:
            events, self._events = self._events, []
        log = self.get_logger()
        for level, msg in events:
            self.pub_events.publish(String(data=msg))
            if msg.startswith("reference rejected"):
                now = time.monotonic()
                if now - self._reject_log_t < 1.0:       # throttle: at most one line per second
                    self._reject_suppressed += 1
                    continue
                if self._reject_suppressed:
                    msg += f" (+{self._reject_suppressed} more rejected since the last report)"
                    self._reject_suppressed = 0
                self._reject_log_t = now
            # (rclpy keys its loggers by call site: one call site per severity)
            if level == "error":
                log.error(msg)
            elif level == "warn":
                log.warning(msg)
            else:
                log.info(msg)

    # ---- callbacks (executor thread) ----------------------------------------------------------------------
    def _take_references(self, sim: Simulator) -> None:
        """Every reference sample waiting in the reader (simulation thread, before the tick)."""
        sub = self.ref_sub
        for _ in range(4000):
            with sub.handle:
                taken = sub.handle.take_message(JointReference, False)
            if taken is None:
                return
            sim.submit_reference(joint_reference_from_msg(taken[0]))

    def destroy_node(self):
        self.ref_node.destroy_node()
        return super().destroy_node()

    def _on_joy(self, m: Joy) -> None:
        self.sim.submit_joy(list(m.axes), list(m.buttons))

    def _on_cmd_vel(self, m: Twist) -> None:
        """A teleop velocity (linear.x, linear.y [m/s], angular.z [rad/s], base frame), clamped to the gait's
        limits (the joystick's full-scale speeds, config/controller.yaml); the same mode rules as the joystick
        (ignored in autonomous). A non-finite command is ignored and counted."""
        v = (m.linear.x, m.linear.y, m.angular.z)
        if not all(math.isfinite(x) for x in v):
            self.cmd_vel_ignored += 1
            self.get_logger().warning(f"ignored a non-finite /cmd_vel ({self.cmd_vel_ignored} so far)",
                                      throttle_duration_sec=5.0)
            return
        axes = self.sim.loop.joystick.axes
        lim = [abs(float(axes[k].scale)) if k in axes else 0.0 for k in ("vx", "vy", "yaw_rate")]
        self.sim.set_command(*(max(-l, min(l, float(x))) for x, l in zip(v, lim)))

    def _on_mode_request(self, m: String) -> None:
        cmd, _, arg = m.data.strip().partition(":")
        cmd = cmd.lower()
        if cmd in ("teleop", "autonomous"):
            ok, msg = self.sim.request_mode(cmd, "mode_request topic")
        elif cmd == "abort":
            ok, msg = self.sim.abort("abort requested (mode_request topic)")
        elif cmd == "start":
            ok, msg = self.sim.start_task(arg or "task")
        elif cmd == "grasp":
            ok, msg = self.sim.grasp(prop=arg or None)
        elif cmd == "release":
            ok, msg = self.sim.release()
        else:
            ok, msg = False, f"unknown request '{m.data}' (teleop|autonomous|abort|start[:id]|grasp[:prop]|release)"
        if ok:
            self.get_logger().info(f"mode_request '{m.data}': {msg}")
        else:
            self.get_logger().warning(f"mode_request '{m.data}': {msg}")

    def _srv_start(self, req, res):
        res.success, res.message = self.sim.start_task("service")
        return res

    def _srv_abort(self, req, res):
        res.success, res.message = self.sim.abort("abort service")
        return res

    def _srv_set_autonomous(self, req, res):
        res.success, res.message = self.sim.request_mode("autonomous" if req.data else "teleop", "set_autonomous service")
        return res

    def _srv_grasp(self, req, res):
        res.success, res.message = self.sim.grasp()
        return res

    def _srv_release(self, req, res):
        res.success, res.message = self.sim.release()
        return res


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.ros.runtime import run_node

    def stop(node: SimNode) -> int:
        failed = node.failed
        node.stop()
        return 1 if failed else 0

    # DDS threads real-time: the 400 Hz references reach the controller through them
    return run_node(SimNode, argv, on_start=lambda n: n.start(), on_stop=stop, realtime_dds=True)

if __name__ == "__main__":
    sys.exit(main())
