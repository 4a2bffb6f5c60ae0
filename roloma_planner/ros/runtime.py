"""Running a node as a process: init, spin until Ctrl-C / SIGTERM / external shutdown, clean up."""
from __future__ import annotations

import contextlib
import sys
from typing import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException, SingleThreadedExecutor


def run_node(factory: Callable[[], "rclpy.node.Node"], argv: list[str] | None = None,
             executor: Callable[[], Executor] = SingleThreadedExecutor, on_start: Callable | None = None,
             on_stop: Callable | None = None, realtime_dds: bool = False) -> int:
    """Create the node with `factory()` after rclpy.init (ROS args from argv / sys.argv), spin it with
    `executor()`, and always call `on_stop(node)` then destroy it. Returns `on_stop`'s int result or 0.
    `realtime_dds`: DDS's threads run SCHED_FIFO 1 (`processes.realtime_children`), the node's own do not."""
    from roloma_planner.processes import realtime_children

    node = None
    code = 0
    try:
        with realtime_children(1) if realtime_dds else contextlib.nullcontext():
            rclpy.init(args=sys.argv if argv is None else [sys.argv[0]] + list(argv))
            node = factory()            # the DDS participant and its threads are created here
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
