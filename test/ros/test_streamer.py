"""The reference streamer process against a fake simulator: it follows the simulator's clock (/clock), not
the wall clock. At 0.3x and 1x real time every sample goes out once, in order, stamped with the sim
time at which it applies and ahead of that time; the stream takes the trajectory's duration of sim time,
so never less than duration / rtf of wall time; the grasp is asked for at the end of the reach phase in
sim time."""
from __future__ import annotations

import time

import numpy as np
import pytest

from roloma_planner.execution import ExecutionSpec
from roloma_planner.system.processes import realtime_children
from roloma_planner.trajectory import Trajectory
from test.conftest import DOMAIN_ID

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]
DURATION = 2.0


def _traj():
    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    n = int(DURATION * 20)
    q = np.tile(robot.q_standing, (n + 1, 1))
    q[:, 7:] += np.linspace(0, 0.1, n + 1)[:, None]
    spec = ExecutionSpec(prop="lever", prop_joint="lever_hinge", grasp=True, grasp_at_s=0.8)
    return Trajectory(np.arange(n + 1) / 20.0, q, np.zeros((n + 1, 24)), np.zeros((n, 18)), np.zeros((n, 4, 3)),
                      np.ones((n, 4), bool), {"joint_names": list(robot.joint_names), "task": "pull_lever",
                                              "execution": spec.to_meta()})


class FakeSim:
    """A simulator's /clock and its mode, grasp and release services, run from the test's one thread.

    Like the real simulator, sim time advances only while this process runs: each `spin` step first
    handles everything that has arrived, stamping each reference with the last /clock published (the sim
    time the streamer could have seen), then advances the clock by `rtf` x the wall time since the last
    step, at most MAX_STEP_S. A test process starved by a loaded host slows the clock rather than
    reading queued samples as late."""

    MAX_STEP_S = 0.01          # [s, sim] the most the clock advances per step (the real sim: 0.0025)

    def __init__(self, rtf: float):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from roloma_msgs.msg import JointReference
        from std_srvs.srv import SetBool, Trigger

        self.rtf, self.sim_now = rtf, 100.0      # [s, sim] the last /clock published
        # its own context, whose DDS threads run SCHED_FIFO 1 as the simulator node's do (`run_node(...,
        # realtime_dds=True)`): a reader pre-empted holding FastDDS's shared-memory locks delays the streamer
        # (processes.realtime_children), and an ordinary test process on a loaded host is pre-empted often
        with realtime_children(1):
            self.ctx = rclpy.Context()
            rclpy.init(context=self.ctx, domain_id=DOMAIN_ID)
            self.node = rclpy.create_node("fake_sim", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.pub_clock = self.node.create_publisher(Clock, "/clock", 10)
        self.received: list[tuple[float, float, object]] = []     # (wall, sim time at arrival, msg)
        self.grasps: list[float] = []
        self.releases: list[float] = []
        self.handled = 0
        self.node.create_subscription(JointReference, "/roloma/reference", self._reference,
                                      QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE))
        self.node.create_service(SetBool, "/roloma/sim/set_autonomous", self._ok)
        self.node.create_service(Trigger, "/roloma/sim/grasp", self._grasp)
        self.node.create_service(Trigger, "/roloma/sim/release", self._release)
        self.wall_last = time.monotonic()

    def spin(self, until, timeout_s: float) -> None:
        """Run the fake simulator until `until()` or `timeout_s` [s, wall]."""
        from rosgraph_msgs.msg import Clock

        from roloma_msgs_py.convert import time_to_msg

        deadline = time.monotonic() + timeout_s
        # SCHED_FIFO 1 while it runs (where permitted): the harness must not be the slow part. Taking 400
        # references per second through rclpy's executor costs an ordinary process a good part of a core;
        # pre-empted by a loaded host it fell behind, and the reliable stream's resends then arrived 0.3-0.9 s late
        with realtime_children(1):
            while not until() and time.monotonic() < deadline:
                self.ex.spin_once(timeout_sec=0.002)
                for _ in range(10000):              # drain what has arrived before the clock moves on
                    before = self.handled
                    self.ex.spin_once(timeout_sec=0.0)
                    if self.handled == before:
                        break
                wall = time.monotonic()
                self.sim_now += min(self.rtf * (wall - self.wall_last), self.MAX_STEP_S)
                self.wall_last = wall
                self.pub_clock.publish(Clock(clock=time_to_msg(self.sim_now)))

    def _reference(self, m):
        self.handled += 1
        self.received.append((time.monotonic(), self.sim_now, m))

    def _ok(self, req, res):
        self.handled += 1
        res.success = True
        return res

    def _grasp(self, req, res):
        self.handled += 1
        self.grasps.append(self.sim_now)
        res.success = len(self.grasps) >= 3         # refused twice (still a little off), then made
        return res

    def _release(self, req, res):
        self.handled += 1
        self.releases.append(self.sim_now)
        res.success = True
        return res

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


@pytest.mark.parametrize("rtf", [0.3, 1.0])
def test_stream_follows_the_sim_clock(processes, rtf):
    from roloma_msgs.msg import WholeBodyTrajectory

    from roloma_msgs_py.convert import trajectory_to_msg
    from roloma_planner.ros import names
    from roloma_planner.ros.settings import load_system_settings
    from roloma_sim.control.settings import load_controller_settings

    cfg = load_system_settings().planner
    rate_hz = load_controller_settings().rate_hz          # the stream runs at the controller's rate
    proc = processes.start_python("streamer", "roloma_planner.ros.nodes.streamer", "--ros-args", "-p", "use_sim_time:=true")
    assert processes.wait_for_line(proc, "streamer ready", 60), proc.lines
    sim = FakeSim(rtf)
    try:
        pub = sim.node.create_publisher(WholeBodyTrajectory, names.topics().execute, 10)
        sim.spin(lambda: pub.get_subscription_count() > 0, 20)
        pub.publish(trajectory_to_msg(_traj(), "tid1", time.time()))
        n = int(DURATION * rate_hz) + 1
        sim.spin(lambda: len(sim.received) >= n and sim.releases, DURATION / rtf + 60)
    finally:
        sim.close()
    msgs = [m for _, _, m in sim.received]
    assert [m.index for m in msgs] == list(range(n)), "every sample once, in order"
    stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs])
    assert np.allclose(np.diff(stamps), 1.0 / rate_hz, atol=1e-6)    # 400 per simulated second
    lead = stamps - np.array([s for _, s, _ in sim.received])
    print(f"rtf {rtf}: lead min {lead.min():.3f} s, max {lead.max():.3f} s; grasps at {sim.grasps}")
    report = [line for line in proc.lines if "smallest lead" in line]       # the streamer's own account
    assert lead.min() > 0.0, ("a sample arrived after its time", report)
    assert lead.max() <= cfg.stream_lookahead_s + cfg.stream_start_delay_s + 0.05
    # paced by the sim clock: the last sample arrives (duration + start delay - lookahead) of sim time after
    # the first, so never sooner than that / rtf of wall time (the clock may run slower, never faster)
    arrival = np.array([s for _, s, _ in sim.received])
    wall = np.array([w for w, _, _ in sim.received])
    expected = DURATION + cfg.stream_start_delay_s - cfg.stream_lookahead_s
    assert expected - 0.05 <= arrival[-1] - arrival[0] <= expected + 0.1, (arrival[-1] - arrival[0], expected)
    assert wall[-1] - wall[0] >= (expected - 0.05) / rtf, (wall[-1] - wall[0], expected / rtf)
    # the grasp at the end of the reach phase, in sim time; retried until made; released at the end
    t_start = stamps[0]
    assert len(sim.grasps) == 3 and sim.grasps[0] >= t_start + 0.8 - 0.02
    assert sim.grasps[-1] - sim.grasps[0] < 0.4 + 0.05
    assert sim.releases and sim.releases[0] >= stamps[-1] - 0.02
    assert proc.alive()
