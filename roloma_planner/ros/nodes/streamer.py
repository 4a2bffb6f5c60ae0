"""The reference streamer: turns a planned trajectory into the controller's reference stream, paced by
the robot's clock (the simulator's /clock), not the wall clock.

    python -m roloma_planner.ros.nodes.streamer

A process of its own (started by `roloma launch`). It receives a roloma_msgs/WholeBodyTrajectory on
/roloma/execute, resamples it (`roloma_planner.execution.ReferenceSchedule`: 400 samples per simulated
second, positions/velocities linear, torques held), asks the mode switcher for autonomous mode, and
then publishes every sample stamped with the sim time at which it applies, `stream_lookahead_s` ahead
of the latest /clock. The controller buffers them and applies each at its stamp: a simulator running
at 0.3x real time gets the motion at 0.3x the wall-clock pace, identical in simulated time. A sample
that would go out after its time is late (the controller rejects it and counts it); the status reports
how many and the smallest lead. It asks the simulator to grasp the task's prop at the end of the
reach phase (retried for the spec's window) and to release it at the end (`GraspSteps`, in sim time),
as the task wrote in the trajectory (meta["execution"]). Status (JSON on /roloma/streamer/status,
latched): {"state": "idle"|"streaming"|"done"|"aborted"|"refused", ...}. /roloma/streamer/stop aborts.
"""
from __future__ import annotations

import json
import sys
import threading
import time


import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from roloma_planner.ros.qos import LATCHED
from roloma_planner.ros.runtime import GuardedNode
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from roloma_msgs.msg import JointReference, WholeBodyTrajectory
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from roloma_msgs_py.convert import reference_schedule_to_msgs, time_from_msg, time_to_msg, trajectory_from_msg
from roloma_planner.ros.parameters import node_settings
from roloma_sim.control.settings import load_controller_settings
from roloma_sim.control.reference import GraspSteps, ReferenceSchedule
from roloma_planner.system.processes import realtime


CLOCK_TIMEOUT_S = 10.0   # [s, wall] no /clock for this long while streaming: the simulator is gone, abort

# reliable: the controller and the recorder get every sample (best effort lost ~10 % at the recorder)
# depth: a reliable KEEP_LAST writer drops unacknowledged samples beyond it; 2000 = 5 s of stream covers a
# recorder that falls behind on a busy machine
REFERENCE_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class Streamer(GuardedNode):
    def __init__(self):
        super().__init__("roloma_streamer")
        cfg, self.params = node_settings(self, "planner", self._on_params, ("stream_lookahead_s", "stream_start_delay_s"))
        T, S = cfg.topics, cfg.services
        self.rate = load_controller_settings().rate_hz     # the controller's rate: one setting
        self._on_params(self.params.settings)
        self.sim_time: float | None = None        # latest /clock [s]
        self.sim_time_wall = 0.0                  # time.monotonic() of its arrival
        # depth 1: the newest sim time, never a queued old one
        self.create_subscription(Clock, T.clock, self._on_clock, 1)
        self.pub_ref = self.create_publisher(JointReference, T.reference, REFERENCE_QOS)
        self.pub_status = self.create_publisher(String, T.streamer_status, LATCHED)
        self.create_subscription(WholeBodyTrajectory, T.execute, self._on_execute, 10)
        self.create_service(Trigger, S.stream_stop, self._on_stop)
        self.cli_mode = self.create_client(SetBool, S.set_autonomous)
        self.cli_grasp = self.create_client(Trigger, S.grasp)
        self.cli_release = self.create_client(Trigger, S.release)
        self.pending = None                    # (trajectory, id, task) waiting to be streamed
        self.current = ""
        self.streaming = False
        self.executor: SingleThreadedExecutor | None = None   # set by `run`; spun between samples
        self.stop = threading.Event()
        self.last_status: dict = {}
        self._status("idle")
        self.create_timer(1.0, self._diagnostics)
        self.get_logger().info("streamer ready")

    def _on_params(self, p) -> None:
        """stream_lookahead_s, stream_start_delay_s [s, sim]: from the next trajectory on."""
        self.lookahead, self.start_delay = p.stream_lookahead_s, p.stream_start_delay_s

    def _status(self, state: str, **kw) -> None:
        if rclpy.ok(context=self.context):
            self.pub_status.publish(String(data=json.dumps({"state": state, **kw})))
            self.last_status = {"state": state, **kw}

    def _diagnostics(self) -> None:
        st = dict(self.last_status)
        late = st.get("late_samples") or 0
        level = "warn" if (late or st.get("state") in ("aborted", "refused")) else "ok"
        self.publish_diagnostics("reference stream", level, f"{st.get('state')}" + (f", {late} late" if late else ""),
                                 {k: v for k, v in st.items() if not isinstance(v, (dict, list))})

    def _on_clock(self, m: Clock) -> None:
        self.sim_time = time_from_msg(m.clock)
        self.sim_time_wall = time.monotonic()

    def _on_stop(self, req, res):
        self.stop.set()
        res.success, res.message = True, "stopping"
        return res

    def _on_execute(self, m: WholeBodyTrajectory) -> None:
        if self.streaming or self.pending is not None:
            self._status("streaming", trajectory_id=self.current, refused=m.trajectory_id)
            self.get_logger().warn(f"refused {m.trajectory_id}: still streaming {self.current}")
            return
        try:
            traj = trajectory_from_msg(m)
        except (ValueError, KeyError) as e:
            self._status("refused", trajectory_id=m.trajectory_id, reason=str(e))
            return
        self.current = m.trajectory_id
        self.stop.clear()
        self.pending = (traj, m.trajectory_id, m.task)

    def run(self, executor: SingleThreadedExecutor) -> None:
        """The process's loop: serve callbacks; stream a trajectory when one has arrived. Returns on shutdown."""
        self.executor = executor
        while rclpy.ok(context=self.context):
            executor.spin_once(timeout_sec=0.05)
            if self.pending is not None:
                job, self.pending = self.pending, None
                self.streaming = True
                try:
                    self._stream(*job)
                finally:
                    self.streaming = False

    def _spin_until(self, fut, timeout: float) -> bool:
        """Serve callbacks (in this thread) until `fut` is done or `timeout` [s] has passed."""
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline and rclpy.ok(context=self.context):
            self.executor.spin_once(timeout_sec=0.01)
        return fut.done()

    def _request_autonomous(self, timeout: float = 5.0) -> tuple[bool, str]:
        if not self.cli_mode.wait_for_service(timeout_sec=timeout):
            return False, "the mode switcher did not answer"
        fut = self.cli_mode.call_async(SetBool.Request(data=True))
        if not self._spin_until(fut, timeout):
            return False, "the mode switcher did not answer"
        r = fut.result()
        return (True, "") if r.success else (False, f"autonomous mode refused: {r.message}")

    def _stream(self, traj, tid: str, task: str) -> None:
        sched = realtime(10)           # above this process's DDS threads (5); back to 5 afterwards
        schedule = ReferenceSchedule(traj, self.rate, tid)
        msgs = reference_schedule_to_msgs(schedule, tid)
        ok, why = self._request_autonomous()
        if ok:
            ok, why = self._wait_for_clock()
        if not ok:
            self._status("refused", trajectory_id=tid, reason=why)
            self.get_logger().warn(f"not executing {tid}: {why}")
            realtime(5)
            return
        schedule.start(self.sim_time + self.start_delay)
        steps = GraspSteps(schedule.spec, schedule.t_start, schedule.t_end)
        self._status("streaming", trajectory_id=tid, samples=schedule.count, sim_time_start=schedule.t_start)
        stats = _StreamStats()
        try:
            self._stream_loop(schedule, steps, msgs, stats)
        finally:
            realtime(5)
            if steps.grasped and not steps.released:
                self.cli_release.call_async(Trigger.Request())
            self._report_stream(tid, schedule, steps, stats, sched)

    def _stream_loop(self, schedule: ReferenceSchedule, steps: GraspSteps, msgs: list, stats: "_StreamStats") -> None:
        """Publish each sample `lookahead` [s, sim] before its time, and ask for the grasp / release at
        their times, until the schedule and the grasp steps are done (or a stop, no clock, shutdown:
        `stats.reason`)."""
        grasp_fut, grasp_asked = None, 0.0
        while not (schedule.done and steps.finished and self.sim_time >= schedule.t_end):
            if self.stop.is_set() or not rclpy.ok(context=self.context):
                stats.reason = "stop requested"
                break
            if time.monotonic() - self.sim_time_wall > CLOCK_TIMEOUT_S:
                stats.reason = f"no simulator clock for {CLOCK_TIMEOUT_S:.0f} s"
                break
            now = self.sim_time
            for k in schedule.due(now, self.lookahead):
                st = schedule.stamp(k)
                stats.lead_min = min(stats.lead_min, st - now)
                stats.late += st < now
                msgs[k].header.stamp = time_to_msg(st)
                self.pub_ref.publish(msgs[k])
            if grasp_fut is not None and (grasp_fut.done() or time.monotonic() - grasp_asked > 2.0):
                r = grasp_fut.result() if grasp_fut.done() else None    # (unanswered for 2 s: failed)
                steps.grasp_result(bool(r is not None and r.success))
                grasp_fut = None
            action = steps.poll(now)
            if action == "grasp":
                grasp_fut = self.cli_grasp.call_async(Trigger.Request())
                grasp_asked = time.monotonic()
            elif action == "release":
                self.cli_release.call_async(Trigger.Request())
            try:       # /clock (100 Hz of sim time), service answers, the stop service
                self.executor.spin_once(timeout_sec=0.005)
            except ExternalShutdownException:
                stats.reason = "shutdown"
                break

    def _report_stream(self, tid: str, schedule: ReferenceSchedule, steps: GraspSteps, stats: "_StreamStats",
                       sched: str) -> None:
        """The final status (done / aborted) of trajectory `tid` and its log line."""
        n = schedule.count
        sent = schedule.next
        state = "done" if sent == n and not stats.reason else "aborted"
        lead_min, late, reason = stats.lead_min, stats.late, stats.reason
        self._status(state, trajectory_id=tid, samples=sent, reason=reason, lead_min_s=lead_min,
                     late_samples=late, scheduling=sched,
                     grasped=steps.grasped if schedule.spec.grasp else None, grasp_attempts=steps.attempts)
        self.get_logger().info(f"{state} {tid}: {sent}/{n} samples at {self.rate:.0f} per simulated second, "
                               f"smallest lead {lead_min:.3f} s, {late} late, grasped {steps.grasped} "
                               f"({sched}){': ' + reason if reason else ''}")

    def _wait_for_clock(self, timeout: float = CLOCK_TIMEOUT_S) -> tuple[bool, str]:
        """A fresh /clock (received after this call): the start time is then based on the current sim time."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout and rclpy.ok(context=self.context):
            if self.sim_time is not None and self.sim_time_wall > t0:
                return True, ""
            self.executor.spin_once(timeout_sec=0.01)
        return False, f"no simulator clock (/clock) for {timeout:.0f} s"



class _StreamStats:
    """What one stream measured: the smallest lead [s, sim] between a sample's send and its time, the
    samples sent late, and why it stopped early ("" if it did not)."""

    def __init__(self):
        self.lead_min = float("inf")
        self.late = 0
        self.reason = ""


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.ros.runtime import run_node

    sys.setswitchinterval(0.0005)      # (one Python thread; should rclpy ever add one, the GIL comes back fast)
    # real-time scheduling for the whole process before rclpy starts its threads (they inherit it): the
    # DDS threads whose locks publish() takes must not be pre-empted by the simulator or the recorder
    how = realtime(5)
    print(f"[streamer] scheduling: {how}", flush=True)
    return run_node(Streamer, argv, executor=_OwnLoop, on_stop=lambda n: n.stop.set())


class _OwnLoop(SingleThreadedExecutor):
    """run_node's executor for the streamer: `spin()` runs the streamer's own loop in this thread."""

    def spin(self) -> None:
        (node,) = self.get_nodes()
        node.run(self)

if __name__ == "__main__":
    raise SystemExit(main())
