"""The host monitor node: publishes the witness's reports in contiguous windows; if the witness dies it
says so and keeps running (a diagnostic never stops the system)."""
import json
import os
import subprocess
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


def _messages(ctx, seconds: float) -> list[dict]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    got: list[dict] = []
    node = rclpy.create_node("host_latency_listener", context=ctx)
    node.create_subscription(String, "/roloma/host/latency", lambda m: got.append(json.loads(m.data)), 50)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    ex.shutdown()
    node.destroy_node()
    return got


def test_host_monitor_publishes_windows_and_survives_its_witness(processes, rclpy_context):
    from roloma_planner.system.host_latency import log_from_messages

    mon = processes.start_python("host", "roloma_planner.ros.nodes.host_monitor")
    assert processes.wait_for_line(mon, "host monitor ready", 30), mon.lines
    msgs = _messages(rclpy_context, 3.0)
    assert len(msgs) >= 4, msgs                                # 2 Hz
    log, windows = log_from_messages(msgs)
    assert log.realtime and log.cpus == os.cpu_count(), log.scheduling
    assert len(windows) == 1 and windows[0][1] - windows[0][0] >= 1.0, windows   # contiguous
    # kill the witness (the monitor's child): the monitor reports it and keeps running
    witness = subprocess.run(["pgrep", "-P", str(mon.popen.pid), "-f", "host_latency_witness"],
                             capture_output=True, text=True).stdout.split()
    assert len(witness) == 1, witness
    os.kill(int(witness[0]), 9)
    assert processes.wait_for_line(mon, "host stalls are no longer recorded", 10), mon.lines[-10:]
    time.sleep(1.0)
    assert mon.alive(), mon.lines[-10:]
    assert _messages(rclpy_context, 1.5) == []                # nothing published any more
