"""The reference streamer: turns a planned trajectory into the controller's 400 Hz reference stream.

    python -m roloma_planner.ros.streamer

A process of its own (started by `roloma launch`), so nothing else competes with its 400 Hz loop for the
Python interpreter: it receives a roloma_msgs/WholeBodyTrajectory on /roloma/execute, resamples it
(`Trajectory.resample`: positions/velocities linear, torques held), asks the mode switcher for
autonomous mode right before the first sample, and publishes JointReference samples
paced by absolute wall-clock deadlines. One Python thread does the work (no executor thread to share
the GIL with): the loop waits for a trajectory, then streams it at SCHED_FIFO (where permitted),
serving service answers and /roloma/streamer/stop between samples (`spin_once(0)` every 8th cycle or
while an answer is due). While it streams it is pinned to one CPU and a hot-standby thread (`_Standby`)
to another, which sends any sample still unsent 2 ms after its deadline: the host can stop one virtual
CPU for ~10 ms. It asks the simulator to grasp the task's prop at the end of the reach phase and to
release it at the end. Status (JSON on /roloma/streamer/status, latched):
{"state": "idle"|"streaming"|"done"|"aborted"|"refused", ...} with the worst lateness and publish time
of the last stream and how many samples the standby sent. /roloma/streamer/stop aborts.
"""
from __future__ import annotations

import gc
import json
import os
import sys
import threading
import time


import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from roloma_msgs.msg import JointReference, WholeBodyTrajectory
from std_msgs.msg import String
from std_srvs.srv import SetBool, Trigger

from roloma_msgs_py.convert import trajectory_from_msg
from roloma_planner.config import load_config
from roloma_planner.processes import realtime

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE,
                     history=HistoryPolicy.KEEP_LAST)


GRASP_RETRY_S = 0.4     # [s] keep asking for the grasp this long after the end of the reach phase
STANDBY_MARGIN_S = 0.002  # [s] the standby sends what the streaming thread has not, this long after the deadline

# reliable: the controller and the recorder get every sample (best effort lost ~10 % at the recorder)
# depth: a reliable KEEP_LAST writer drops unacknowledged samples beyond it; 2000 = 5 s of stream covers a
# recorder that falls behind on a busy machine
REFERENCE_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


class Streamer(Node):
    def __init__(self):
        super().__init__("roloma_streamer")
        self.declare_parameter("config", "system")
        cfg = load_config(str(self.get_parameter("config").value))
        T, S, P = cfg["topics"], cfg["services"], cfg["planner"]
        self.rate = float(P["stream_rate_hz"])
        self.grasp_tasks = set(P["grasp_tasks"])
        self.pub_ref = self.create_publisher(JointReference, T["reference"], REFERENCE_QOS)
        self.pub_status = self.create_publisher(String, T["streamer_status"], LATCHED)
        self.create_subscription(WholeBodyTrajectory, T["execute"], self._on_execute, 10)
        self.create_service(Trigger, S["stream_stop"], self._on_stop)
        self.cli_mode = self.create_client(SetBool, S["set_autonomous"])
        self.cli_grasp = self.create_client(Trigger, S["grasp"])
        self.cli_release = self.create_client(Trigger, S["release"])
        self.pending = None                    # (trajectory, id, task) waiting to be streamed
        self.current = ""
        self.streaming = False
        self.executor: SingleThreadedExecutor | None = None   # set by `run`; spun between samples
        self.stop = threading.Event()
        self._status("idle")
        self.get_logger().info("streamer ready")

    def _status(self, state: str, **kw) -> None:
        if rclpy.ok(context=self.context):
            self.pub_status.publish(String(data=json.dumps({"state": state, **kw})))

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
        ref = traj.resample(self.rate)
        names = list(traj.meta.get("joint_names", []))
        n = len(ref["t"])
        msgs = [JointReference(name=names, position=ref["q_joints"][i].tolist(), velocity=ref["v_joints"][i].tolist(),
                               effort=ref["tau"][i].tolist(), index=i, count=n, trajectory_id=tid) for i in range(n)]
        grasp_at = int(traj.meta.get("task_params", {}).get("reach_time", 0.0) * self.rate) \
            if task in self.grasp_tasks else -1
        # everything is prepared: switch to autonomous right before the first sample, so the controller
        # never waits for references (it would blend to its safe stand after a timeout)
        ok, why = self._request_autonomous()
        if not ok:
            self._status("refused", trajectory_id=tid, reason=why)
            self.get_logger().warn(f"not executing {tid}: {why}")
            return
        self._status("streaming", trajectory_id=tid, samples=n)
        gc.collect()
        gc.disable()                   # no collector pauses inside the 2.5 ms cycle
        sender = _SampleSender(self, msgs, self.rate)
        standby = _Standby(sender).start()
        grasp_fut = None
        grasped = False
        retry_until = grasp_at + int(GRASP_RETRY_S * self.rate)
        next_ask = grasp_at            # sample index at which to ask for the grasp (again)
        cycle = 0
        try:
            while sender.next < n:
                if self.stop.is_set() or not rclpy.ok(context=self.context):
                    break
                i = sender.send_due() - 1      # the last sample sent (by this thread or the standby)
                cycle += 1
                # grasp at the end of the reach phase; while the gripper is still a little off the handle
                # the simulator refuses, so ask again every 20 ms for GRASP_RETRY_S
                if grasp_at >= 0 and not grasped and grasp_at <= i <= retry_until:
                    if grasp_fut is not None and grasp_fut.done():
                        grasped = bool(grasp_fut.result() and grasp_fut.result().success)
                        grasp_fut = None
                    if not grasped and grasp_fut is None and i >= next_ask:
                        grasp_fut = self.cli_grasp.call_async(Trigger.Request())
                        next_ask = i + 8
                # answers and the stop service, between samples (one callback, ~0.1 ms)
                if grasp_fut is not None or cycle % 8 == 0:
                    try:
                        self.executor.spin_once(timeout_sec=0.0)
                    except ExternalShutdownException:
                        break
                delay = sender.deadline(sender.next) - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
        finally:
            standby.stop()
            gc.enable()
            realtime(5)
            if grasp_at >= 0:
                self.cli_release.call_async(Trigger.Request())
            sent = sender.next
            state = "done" if sent == n else "aborted"
            self._status(state, trajectory_id=tid, samples=sent, late_max_ms=sender.late_max * 1e3,
                         publish_max_ms=sender.pub_max * 1e3, standby_samples=sender.by_standby,
                         cpus=standby.cpus, scheduling=sched, grasped=grasped if grasp_at >= 0 else None)
            self.get_logger().info(f"{state} {tid}: {sent}/{n} samples at {self.rate:.0f} Hz, latest wake-up "
                                   f"{sender.late_max * 1e3:.1f} ms, longest publish {sender.pub_max * 1e3:.1f} ms, "
                                   f"{sender.by_standby} sent by the standby ({sched})")


class _SampleSender:
    """Publishes the prepared samples in order, each exactly once, at their deadlines (t0 + i / rate on
    `time.perf_counter`), from whichever thread gets there first; stamps each with the publish time."""

    def __init__(self, node: Streamer, msgs: list, rate: float):
        self.node, self.msgs, self.rate = node, msgs, rate
        self.lock = threading.Lock()
        self.next = 0                              # the first sample not yet sent
        self.late_max = self.pub_max = 0.0         # [s] worst lateness at publish, longest publish()
        self.by_standby = 0
        self.t0 = time.perf_counter()

    def deadline(self, i: int) -> float:
        return self.t0 + i / self.rate

    def send_due(self, standby: bool = False) -> int:
        """Publish every sample whose deadline has passed; returns the index of the next one."""
        with self.lock:
            while self.next < len(self.msgs) and self.deadline(self.next) <= time.perf_counter() + 1e-4:
                msg = self.msgs[self.next]
                now = time.perf_counter()
                self.late_max = max(self.late_max, now - self.deadline(self.next))
                msg.header.stamp = self.node.get_clock().now().to_msg()
                self.node.pub_ref.publish(msg)
                self.pub_max = max(self.pub_max, time.perf_counter() - now)
                self.by_standby += standby
                self.next += 1
            return self.next


class _Standby:
    """Hot standby for the stream on a second CPU. The host can deschedule one virtual CPU for up to
    ~10 ms (measured here on the idle machine: `host_latency`, silent spans of one CPU) and a timer on
    that CPU fires only when it runs again. So while a trajectory streams, the streaming thread is
    pinned to one CPU and this thread to another; it wakes STANDBY_MARGIN_S after each deadline and, if
    that sample has not been sent yet, sends what is due. One CPU: no standby."""

    def __init__(self, sender: _SampleSender):
        self.sender = sender
        self.done = threading.Event()
        self.thread: threading.Thread | None = None
        self.old_affinity = None
        self.cpus: list[int] = []

    def start(self) -> "_Standby":
        try:
            allowed = sorted(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            return self
        if len(allowed) < 2:
            return self
        self.old_affinity = set(allowed)
        self.cpus = allowed[:2]
        os.sched_setaffinity(0, {self.cpus[0]})    # this (the streaming) thread
        # created from the streaming thread: inherits its SCHED_FIFO priority
        self.thread = threading.Thread(target=self._run, name="stream-standby", daemon=True)
        self.thread.start()
        return self

    def _run(self) -> None:
        os.sched_setaffinity(0, {self.cpus[1]})
        s = self.sender
        while not self.done.is_set() and s.next < len(s.msgs):
            k = s.next
            delay = s.deadline(k) + STANDBY_MARGIN_S - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            if s.next == k and not self.done.is_set():
                s.send_due(standby=True)

    def stop(self) -> None:
        self.done.set()
        if self.thread is not None:
            self.thread.join(1.0)
        if self.old_affinity is not None:
            os.sched_setaffinity(0, self.old_affinity)


def main(argv: list[str] | None = None) -> int:
    from .runtime import run_node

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
