"""Running a node as a process: init, spin until Ctrl-C / SIGTERM / external shutdown, clean up."""
from __future__ import annotations

import contextlib
import functools
import os
import sys
import threading
import traceback
from typing import Callable

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import (ConditionReachedException, Executor, ExternalShutdownException, MultiThreadedExecutor,
                             ShutdownException, SingleThreadedExecutor, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy_impl
from rclpy.node import Node
from roloma_planner.ros import names

T = names.topics()            # topic names: config/system.yaml


class GuardedNode(Node):
    """A Node whose service, subscription and timer callbacks never let an exception escape: an
    unexpected error is logged with its traceback and counted (`callback_errors`); a service answers
    success = false with the reason (its `reason` or `message` field), and the node keeps serving.
    (An escaping exception ends rclpy's spin, and with it the process.)"""

    callback_errors = 0

    def _guard(self, what: str, fn: Callable, service: bool = False) -> Callable:
        @functools.wraps(fn)
        def guarded(*args):
            try:
                return fn(*args)
            except Exception as e:      # the whole point: contain it, report it, keep serving
                self.callback_errors += 1
                self.get_logger().error(f"{what}: unexpected {type(e).__name__}: {e}\n{traceback.format_exc()}")
                if service and len(args) >= 2:
                    res = args[1]
                    if hasattr(res, "success"):
                        res.success = False
                    for field in ("reason", "message"):
                        if hasattr(res, field):
                            setattr(res, field, f"unexpected error in {what} (logged; the node keeps running): "
                                               f"{type(e).__name__}: {e}")
                    return res
                return None
        return guarded

    def publish_diagnostics(self, what: str, level: str, message: str, values: dict) -> None:
        """One diagnostic_msgs/DiagnosticStatus on /diagnostics (level "ok" | "warn" | "error"), named
        '<node>: <what>', with `values` as key-value pairs (Foxglove plots them)."""
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        if not hasattr(self, "_pub_diagnostics"):
            self._pub_diagnostics = self.create_publisher(DiagnosticArray, T.diagnostics, 10)
        st = DiagnosticStatus(level={"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN}.get(level, DiagnosticStatus.ERROR),
                              name=f"{self.get_name()}: {what}", message=message, hardware_id="roloma")
        st.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
        arr = DiagnosticArray(status=[st])
        arr.header.stamp = self.get_clock().now().to_msg()
        self._pub_diagnostics.publish(arr)

    def create_service(self, srv_type, srv_name, callback, **kw):
        return super().create_service(srv_type, srv_name, self._guard(f"service {srv_name}", callback, True), **kw)

    def create_subscription(self, msg_type, topic, callback, qos_profile, **kw):
        return super().create_subscription(msg_type, topic, self._guard(f"subscription {topic}", callback),
                                           qos_profile, **kw)

    def create_timer(self, timer_period_sec, callback, **kw):
        return super().create_timer(timer_period_sec, self._guard("timer", callback), **kw)


class PooledExecutor(MultiThreadedExecutor):
    """rclpy's MultiThreadedExecutor without its busy loop. rclpy 7.1 hands a ready callback to its thread pool,
    then yields the same task again, and submits it again, on every turn of its loop until a pool thread has
    started it. On a loaded host that is thousands of turns a second: the idle planner (nice 19) spent 0.9 of a
    core there (its 10 Hz status subscription was dispatched ~1100 times a second), and the GIL it held slowed
    the solver beside it. Here a task already waiting in the pool is not submitted again: the loop waits (up to
    50 ms) for a pool thread to take it."""

    def __init__(self, num_threads: int, *, context=None):
        super().__init__(num_threads=num_threads, context=context)
        self._queued: set = set()               # tasks submitted to the pool, not yet started by a pool thread
        self._queue_cv = threading.Condition()

    def _run(self, task) -> None:
        with self._queue_cv:
            self._queued.discard(task)
            self._queue_cv.notify_all()
        task()

    def _spin_once_impl(self, timeout_sec=None, wait_condition=lambda: False) -> None:
        try:
            task, _, _ = self.wait_for_ready_callbacks(timeout_sec, None, wait_condition)
        except (ExternalShutdownException, ShutdownException, TimeoutException, ConditionReachedException):
            return
        with self._queue_cv:
            if task in self._queued:
                self._queue_cv.wait_for(lambda: task not in self._queued, timeout=0.05)
                return
            self._queued.add(task)
        self._executor.submit(self._run, task)
        self._futures.append(task)
        for future in self._futures[:]:
            if future.done():
                self._futures.remove(future)
                future.result()  # raise any exceptions


def init_and_create(factory: Callable[[], "rclpy.node.Node"], args: list[str]) -> "rclpy.node.Node":
    """rclpy.init(args) then `factory()`. A bad argument, parameter or config file ends the process with one line
    on stderr and exit code 2 (SystemExit), as the command line does: no traceback, no half-started node."""
    try:
        rclpy.init(args=args)
        return factory()            # the DDS participant and its threads are created here
    except (OSError, ValueError, ParameterException, _rclpy_impl.RCLError) as e:
        prog = os.path.basename(args[0]) if args and args[0] else "node"
        text = str(e).strip()
        print(f"{prog}: error: {text.splitlines()[0] if text else type(e).__name__}", file=sys.stderr)
        rclpy.try_shutdown()
        raise SystemExit(2) from None


def run_node(factory: Callable[[], "rclpy.node.Node"], argv: list[str] | None = None,
             executor: Callable[[], Executor] = SingleThreadedExecutor, on_start: Callable | None = None,
             on_stop: Callable | None = None, realtime_dds: bool = False) -> int:
    """Create the node with `factory()` after rclpy.init (ROS args from argv / sys.argv), spin it with
    `executor()`, and always call `on_stop(node)` then destroy it. Returns `on_stop`'s int result or 0.
    `realtime_dds`: DDS's threads run SCHED_FIFO 1 (`processes.realtime_children`), the node's own do not."""
    from roloma_planner.system.processes import realtime_children

    node = None
    code = 0
    try:
        with realtime_children(1) if realtime_dds else contextlib.nullcontext():
            node = init_and_create(factory, sys.argv if argv is None else [sys.argv[0]] + list(argv))
        why = os.environ.get("ROLOMA_RESTARTED")
        if why:                             # (set by the launcher's supervisor; recorded on /rosout)
            node.get_logger().warning(f"restarted by the launcher: {why}")
        if on_start is not None:
            on_start(node)
        ex = executor()
        ex.add_node(node)
        ex.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            if on_stop is not None:
                code = int(on_stop(node) or 0)
            node.destroy_node()
        rclpy.try_shutdown()
    return code
