"""The ROS 2 simulator node as a subprocess on an isolated domain: joint states at 400 Hz, references over
ROS accepted / rejected, the latched mode topic, services."""
from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from test.ros.launched import spin_until

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


@pytest.fixture
def sim_node(processes, rclpy_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    proc = processes.start_python("sim", "roloma_planner.ros.nodes.simulator", "--ros-args", "-p", "task:=turn_wheel",
                                  "-p", "realtime:=true", "-p", "mocap_rate_hz:=50.0")
    assert processes.wait_for_line(proc, "roloma_sim ready", 60), "\n".join(proc.lines)
    node = rclpy.create_node("roloma_sim_test", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    yield node, ex, proc
    ex.shutdown()
    node.destroy_node()
    assert proc.alive(), "simulator node died:\n" + "\n".join(proc.lines[-30:])


def _reference(names, q, index, count, tid, stamp=0.0):
    from roloma_msgs.msg import JointReference

    from roloma_msgs_py.convert import time_to_msg

    m = JointReference()
    m.header.stamp = time_to_msg(stamp)
    m.name = list(names)
    m.position = [float(x) for x in q]
    m.velocity = [0.0] * len(names)
    m.effort = [0.0] * len(names)
    m.index, m.count, m.trajectory_id = index, count, tid
    return m


def test_sim_node_topics_references_and_mode(sim_node):
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from roloma_msgs.msg import JointReference
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from std_srvs.srv import SetBool, Trigger

    from roloma_planner.model.robot import load_robot

    node, ex, proc = sim_node
    robot = load_robot()
    # ---- the mode topic is latched: a late subscriber gets the current mode --------------------------
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)
    modes: list[str] = []
    node.create_subscription(String, "/roloma/mode", lambda m: modes.append(m.data), latched)
    assert spin_until(ex, lambda: bool(modes), 15.0), "no latched mode message"
    assert modes[0] == "teleop"
    # ---- joint states at ~400 Hz ----------------------------------------------------------------------
    js: list[tuple[float, float, int]] = []
    node.create_subscription(
        JointState, "/joint_states",
        lambda m: js.append((time.monotonic(), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, len(m.name))), 1000)
    status: list[dict] = []
    node.create_subscription(String, "/roloma/sim/status", lambda m: status.append(json.loads(m.data)), 10)
    events: list[str] = []
    node.create_subscription(String, "/roloma/sim/events", lambda m: events.append(m.data), 50)
    assert spin_until(ex, lambda: len(js) > 50, 15.0), "no joint states"
    js.clear()
    spin_until(ex, lambda: False, 2.0)
    assert len(js) > 100 and all(n == 18 for _, _, n in js)
    wall_rate = (len(js) - 1) / (js[-1][0] - js[0][0])
    stamps = np.array([s for _, s, _ in js])
    sim_rate = (len(stamps) - 1) / (stamps[-1] - stamps[0])
    # the control tick of each message: tick i runs at the first physics step at or after i / 400 s (1 kHz physics:
    # stamps i / 400 + 0 or 1 ms), so floor(400 t) numbers the ticks
    ticks = np.floor(stamps * 400.0 + 1e-6).astype(np.int64)
    steps = np.diff(ticks)
    print(f"joint states: {wall_rate:.0f} Hz wall, {sim_rate:.1f} Hz sim time, {len(js)} messages, "
          f"{int(np.sum(steps - 1))} lost by this subscriber")
    # one per control tick: never two in a tick, consecutive ticks as a rule (a gap is a message this subscriber
    # lost on a loaded host; the simulator's own pace is `roloma bench sim`'s)
    assert np.all(steps >= 1) and np.median(steps) == 1
    # (the wall rate follows the host's speed, printed, not asserted: everything runs in sim time, and how fast the
    # simulator runs is `roloma bench sim`'s; it was 172 Hz with a whole second running system on this machine)
    # ---- a valid reference over ROS is accepted (index 0 starts a task: autonomous) --------------------
    pub = node.create_publisher(JointReference, "/roloma/reference", 10)
    assert spin_until(ex, lambda: pub.get_subscription_count() > 0, 30.0)      # discovery, slow when loaded
    names = list(robot.joint_names)

    def counters():
        return status[-1]["references"] if status else {}

    # one clock: a sample applies at its stamp (sim time); one stamped in the past is late and refused
    pub.publish(_reference(names, robot.q_arm_parked, 0, 2, "ros-late", stamp=0.0))
    assert spin_until(ex, lambda: bool(status) and status[-1]["controller"]["late"] >= 1, 10.0), status[-1:]
    assert counters().get("references_accepted", 0) == 0
    # 2 s (sim) ahead of the last joint state this test has read: on a loaded host that state can be seconds old
    # (the CI run beside a whole mission read it late, and a sample 0.3 s ahead of it arrived late and was refused)
    now = js[-1][1] + 1.7
    pub.publish(_reference(names, robot.q_arm_parked, 0, 2, "ros-test", stamp=now + 0.3))
    assert spin_until(ex, lambda: counters().get("references_accepted", 0) >= 1, 10.0), status[-1:]
    assert spin_until(ex, lambda: "autonomous" in modes, 15.0), modes
    # ---- a NaN reference is rejected, counted and logged ----------------------------------------------
    bad = np.array(robot.q_arm_parked, dtype=float)
    bad[2] = math.nan
    pub.publish(_reference(names, bad, 1, 2, "ros-test", stamp=now + 0.31))
    assert spin_until(ex, lambda: counters().get("references_rejected", 0) >= 1, 10.0), status[-1:]
    assert counters()["references_accepted"] == 1
    assert spin_until(ex, lambda: any("reference rejected" in e and "non-finite" in e for e in events), 5.0)
    assert spin_until(ex, lambda: any("reference rejected" in line for line in proc.lines), 5.0)
    assert spin_until(ex, lambda: "non-finite" in status[-1]["controller"]["last_rejection"], 5.0), status[-1]
    st = status[-1]
    assert not st["fell"]
    # ---- services: mode switch and a refused grasp -----------------------------------------------------
    cli = node.create_client(SetBool, "/roloma/sim/set_autonomous")
    assert cli.wait_for_service(timeout_sec=10.0)
    fut = cli.call_async(SetBool.Request(data=False))
    ex.spin_until_future_complete(fut, timeout_sec=10.0)
    assert fut.result() is not None and fut.result().success
    assert spin_until(ex, lambda: modes[-1] == "teleop", 5.0), modes
    g = node.create_client(Trigger, "/roloma/sim/grasp")
    assert g.wait_for_service(timeout_sec=10.0)
    fut = g.call_async(Trigger.Request())
    ex.spin_until_future_complete(fut, timeout_sec=10.0)
    assert fut.result() is not None and not fut.result().success and "cm from the gripper" in fut.result().message
    # ---- a second late subscriber still gets the (new) latched mode --------------------------------
    late: list[str] = []
    node.create_subscription(String, "/roloma/mode", lambda m: late.append(m.data), latched)
    assert spin_until(ex, lambda: bool(late), 10.0) and late[-1] == "teleop"
