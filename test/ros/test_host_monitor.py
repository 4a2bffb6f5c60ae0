"""The host monitor node: publishes the witness's reports in contiguous windows; if the witness dies it
says so and keeps running (a diagnostic never stops the system)."""
import json
import os
import subprocess
import time

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


class _Listener:
    """One subscriber to /roloma/host/latency for the whole test, so "nothing more arrives" is heard by a
    subscriber known to be matched (a fresh one might not be discovered yet on a loaded host)."""

    def __init__(self, ctx):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String

        self.got: list[dict] = []
        self.node = rclpy.create_node("host_latency_listener", context=ctx)
        self.node.create_subscription(String, "/roloma/host/latency",
                                      lambda m: self.got.append(json.loads(m.data)), 50)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)

    def spin(self, seconds: float, until=lambda: False) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end and not until():
            self.ex.spin_once(timeout_sec=0.05)

    def take(self) -> list[dict]:
        got, self.got = self.got, []
        return got

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()


def test_host_monitor_publishes_windows_and_survives_its_witness(processes, rclpy_context):
    mon = processes.start_python("host", "roloma_planner.ros.nodes.host_monitor")
    assert processes.wait_for_line(mon, "host monitor ready", 30), mon.lines
    listener = _Listener(rclpy_context)
    try:
        _check_windows_then_kill_the_witness(processes, mon, listener)
    finally:
        listener.close()


def _check_windows_then_kill_the_witness(processes, mon, listener: _Listener) -> None:
    from roloma_planner.system.host_latency import log_from_messages

    listener.spin(30.0, until=lambda: bool(listener.got))      # matched (discovery may be slow when loaded)
    assert listener.got, "no host latency report in 30 s"
    listener.take()
    listener.spin(3.0)
    msgs = listener.take()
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
    listener.spin(1.0)
    listener.take()                                            # (the last window, sent as it died)
    listener.spin(1.5)
    assert mon.alive(), mon.lines[-10:]
    assert listener.take() == []                               # nothing published any more
