"""One clock: the same trajectory executed over ROS (simulator node + reference streamer processes) with
the simulator at 0.3x, 0.5x and 1x real time gives the same executed motion. Everything is compared in
sim time: the joint trajectory measured from the first sample's time (from the recording), the wheel angle
and the tracking error the simulator reports."""
from __future__ import annotations

import json
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(600)]
RTFS = (1.0, 0.5, 0.3)


class Probe:
    """Reads /clock, /joint_states (the latest), /roloma/odom, the wheel's mocap pose, /roloma/sim/outcome."""

    def __init__(self, ctx):
        import rclpy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Odometry
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from rosgraph_msgs.msg import Clock
        from roloma_msgs.msg import WholeBodyTrajectory
        from sensor_msgs.msg import JointState
        from std_msgs.msg import String

        self.node = rclpy.create_node("probe", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.t = -1.0
        self.js: list[np.ndarray] = []            # (the latest joint positions, for the start state)
        self.odom = None
        self.wheel = None
        self.outcomes: list[dict] = []
        n = self.node
        n.create_subscription(Clock, "/clock", lambda m: setattr(self, "t", m.clock.sec + m.clock.nanosec * 1e-9), 1)
        n.create_subscription(JointState, "/joint_states", lambda m: self.js.append(np.array(m.position)), 1)
        n.create_subscription(Odometry, "/roloma/odom", lambda m: setattr(self, "odom", m), 1)
        n.create_subscription(PoseStamped, "/roloma/mocap/wheel/pose", lambda m: setattr(self, "wheel", m), 1)
        n.create_subscription(String, "/roloma/sim/outcome", lambda m: self.outcomes.append(json.loads(m.data)),
                              QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.pub = n.create_publisher(WholeBodyTrajectory, "/roloma/execute", 10)

    def spin_until(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not cond() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.01)
        return cond()

    def state(self):
        from roloma_planner.requests import Pose

        p, o = self.odom.pose.pose.position, self.odom.pose.pose.orientation
        q = np.concatenate([[p.x, p.y, p.z, o.x, o.y, o.z, o.w], self.js[-1]])
        wp, wo = self.wheel.pose.position, self.wheel.pose.orientation
        return q, Pose([wp.x, wp.y, wp.z], [wo.x, wo.y, wo.z, wo.w])

    def streamer_subscribed(self) -> bool:
        return any(i.node_name == "roloma_streamer"
                   for i in self.node.get_subscriptions_info_by_topic("/roloma/execute"))

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()


def _recorded_motion(bag, trajectory_id: str) -> list:
    """(sim time from the trajectory's first sample [s], joint positions) of every recorded joint state (the
    recorder, a process of its own, keeps up with 400 Hz on a loaded machine where a probe in the test
    process may drop messages)."""
    from roloma_planner.ros.bag import read_messages

    first, js = None, []
    for topic, _, m in read_messages(bag, ["/roloma/reference", "/joint_states"]):
        stamp = m.header.stamp.sec + m.header.stamp.nanosec * 1e-9
        if topic == "/roloma/reference":
            if m.index == 0 and m.trajectory_id == trajectory_id:
                first = stamp
        else:
            js.append((stamp, np.array(m.position)))
    assert first is not None, "the first sample is not in the recording"
    return [(t - first, q) for t, q in js]


def _run(processes, ctx, rtf: float, traj_holder: dict, bag) -> dict:
    import os
    import signal

    from roloma_msgs_py.convert import trajectory_to_msg

    rec = processes.start_python(f"rec{rtf}", "roloma_planner.ros.nodes.recorder", str(bag))
    sim = processes.start_python(f"sim{rtf}", "roloma_planner.ros.nodes.simulator", "--ros-args", "-p", "realtime:=true",
                                 "-p", f"real_time_factor:={rtf}")
    streamer = processes.start_python(f"streamer{rtf}", "roloma_planner.ros.nodes.streamer", "--ros-args",
                                      "-p", "use_sim_time:=true")
    assert processes.wait_for_line(sim, "roloma_sim ready", 60), sim.lines
    assert processes.wait_for_line(streamer, "streamer ready", 60), streamer.lines
    assert processes.wait_for_line(rec, "recording /joint_states", 60), rec.lines
    probe = Probe(ctx)
    try:
        assert probe.spin_until(lambda: probe.t >= 1.5 and probe.odom is not None and probe.wheel is not None
                                and probe.js, 60)
        if "traj" not in traj_holder:                # planned once, from the standing robot and the wheel's pose
            from roloma_planner.planner import plan

            q, wheel = probe.state()
            res = plan("turn_wheel", q_start=q, target=wheel, params={"rate_hz": 25.0})
            assert res.success, res.reason
            traj_holder["traj"] = res.trajectory
        # the streamer's own subscription (the recorder subscribes to /roloma/execute too: a count alone
        # may be the recorder's, and a trajectory published before the streamer has matched is lost)
        assert probe.spin_until(probe.streamer_subscribed, 20), probe.node.get_subscriptions_info_by_topic(
            "/roloma/execute")
        probe.pub.publish(trajectory_to_msg(traj_holder["traj"], f"wheel{rtf}", time.time()))
        assert probe.spin_until(lambda: probe.outcomes, 4.5 / rtf + 60), (sim.lines[-20:], streamer.lines[-20:])
        os.killpg(rec.popen.pid, signal.SIGINT)
        assert rec.popen.wait(30) == 0, rec.lines
        return {"outcome": probe.outcomes[-1], "js": _recorded_motion(bag, f"wheel{rtf}")}
    finally:
        probe.close()
        processes.stop(timeout=5.0)
        processes.procs.clear()


def test_same_motion_at_any_simulator_pace(processes, rclpy_context, tmp_path):
    traj: dict = {}
    runs = {rtf: _run(processes, rclpy_context, rtf, traj, tmp_path / f"bag{rtf}") for rtf in RTFS}
    grid = np.arange(0.0, 4.2, 0.05)                  # sim time from the first sample [s]
    motion = {}
    for rtf, r in runs.items():
        o = r["outcome"]
        print(f"[{rtf}x] wheel {np.degrees(o['prop_motion_rad']['wheel_hinge']):.2f} deg, tracking error "
              f"{o['tracking_error_max_rad']:.4f} rad, grasped '{o['grasped']}', {o['late_samples']} late")
        assert o["outcome"] == "completed" and o["grasped"] == "wheel" and not o["fell"]
        assert o["late_samples"] == 0 and o["missing_samples"] == 0
        t = np.array([t for t, _ in r["js"]])
        q = np.array([q for _, q in r["js"]])
        motion[rtf] = np.array([q[np.argmin(np.abs(t - g))] for g in grid])
    ref = runs[1.0]["outcome"]
    for rtf in RTFS[1:]:
        o = runs[rtf]["outcome"]
        assert o["prop_motion_rad"]["wheel_hinge"] == pytest.approx(ref["prop_motion_rad"]["wheel_hinge"], rel=0.02)
        assert o["tracking_error_max_rad"] == pytest.approx(ref["tracking_error_max_rad"], rel=0.05, abs=0.005)
        diff = float(np.max(np.abs(motion[rtf] - motion[1.0])))
        print(f"[{rtf}x vs 1x] largest joint difference along the motion {diff:.4f} rad")
        assert diff < 0.02
