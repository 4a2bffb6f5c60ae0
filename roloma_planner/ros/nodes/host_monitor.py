"""The host monitor: records when the machine itself could not run anything.

    python -m roloma_planner.ros.nodes.host_monitor

A process of its own (started by `roloma launch`) around `roloma_planner.system.host_latency.Witness`. Every
0.5 s it publishes std_msgs/String JSON on /roloma/host/latency:

    {"scheduling": "SCHED_FIFO 99", "cpus": 2, "period_us": 250, "threshold_us": 500,
     "window": [t0, t1],                 # the witness was running over this span (CLOCK_REALTIME s)
     "silent": [[cpu, t0, t1], ...],     # a CPU's witness woke > threshold_us late at t1, last seen at t0
     "machine_stalls": [[t0, t1], ...]}  # where every CPU was silent (computed on this window alone)

so a recording tells a gap caused by the software from one in which the hypervisor paused the whole
machine (`host_latency.machine_stalls` over all messages). Machine stalls >= 5 ms are logged as warnings.
Should the witness die, the monitor logs it and stops publishing; the rest of the system runs on.
"""
from __future__ import annotations

import json
import threading

from roloma_planner.ros.runtime import GuardedNode
from std_msgs.msg import String

from roloma_planner.ros.settings import load_system_settings
from roloma_planner.system.host_latency import Witness, machine_stalls

PUBLISH_PERIOD_S = 0.5
WARN_STALL_S = 0.005


class HostMonitor(GuardedNode):
    def __init__(self):
        super().__init__("roloma_host_monitor")
        self.declare_parameter("config", "system")
        cfg = load_system_settings(str(self.get_parameter("config").value))
        opts = cfg.host_monitor
        self.pub = self.create_publisher(String, cfg.topics.host_latency, 50)
        self.pending: list[tuple[int, float, float]] = []
        self.lock = threading.Lock()
        self.witness = Witness(opts.period_us, opts.threshold_us,
                               on_silent=self._on_silent).start()
        log = self.witness.log
        self.window_start = log.alive_until or self.get_clock().now().nanoseconds * 1e-9
        self.get_logger().info(f"host monitor ready: witness on {log.cpus} CPUs, {log.scheduling}, "
                               f"{log.period_us} µs period, reports wake-ups > {log.threshold_us} µs late")
        self.timer = self.create_timer(PUBLISH_PERIOD_S, self._publish)

    def _on_silent(self, cpu: int, t0: float, t1: float) -> None:
        with self.lock:
            self.pending.append((cpu, t0, t1))

    def _publish(self) -> None:
        dead = not self.witness.alive()
        with self.lock, self.witness.lock:
            silent, self.pending = self.pending, []
            log = self.witness.log
            end = max(log.alive_until, self.window_start)
        per_cpu: dict[int, list] = {c: [] for c in range(log.cpus)}
        for c, a, b in silent:
            per_cpu.setdefault(c, []).append((a, b))
        stalls = machine_stalls(per_cpu, log.cpus) if log.realtime else []
        for a, b in stalls:
            if b - a >= WARN_STALL_S:
                self.get_logger().warning(f"the host stalled every CPU for {(b - a) * 1e3:.1f} ms")
        msg = {"scheduling": log.scheduling, "cpus": log.cpus, "period_us": log.period_us,
               "threshold_us": log.threshold_us, "window": [self.window_start, end],
               "silent": [[c, a, b] for c, a, b in silent], "machine_stalls": [list(s) for s in stalls]}
        self.window_start = end
        self.pub.publish(String(data=json.dumps(msg)))
        if dead:
            # a diagnostic must not stop the robot: say so once and publish nothing more (no windows, so a
            # recording shows where the host was not watched)
            self.get_logger().error(f"the host latency witness exited ({self.witness.proc.returncode}); "
                                    "host stalls are no longer recorded")
            self.timer.cancel()


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.ros.runtime import run_node

    return run_node(HostMonitor, argv, on_stop=lambda n: n.witness.stop())


if __name__ == "__main__":
    raise SystemExit(main())
