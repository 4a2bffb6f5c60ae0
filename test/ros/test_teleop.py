"""Teleop over ROS (issue 15, item 1 in part): `/joy` and `/cmd_vel` drive the robot in teleop and are ignored in
autonomous; a non-finite `/cmd_vel` is ignored. Asserted on a recording of the simulator node."""
from __future__ import annotations

import math
import os
import signal
import time

import numpy as np
import pytest

from roloma_planner.model.geometry import quaternion_yaw
from test.ros.launched import spin_until

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]


def test_joy_and_cmd_vel_drive_in_teleop_only(processes, rclpy_context, tmp_path):
    import rclpy
    from geometry_msgs.msg import Twist
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import Joy
    from std_srvs.srv import SetBool

    from roloma_planner.ros import names
    from roloma_planner.ros.bag import read_messages

    sim = processes.start_python("sim", "roloma_planner.ros.nodes.simulator", "--ros-args", "-p", "realtime:=true")
    assert processes.wait_for_line(sim, "roloma_sim ready", 90), "\n".join(sim.lines[-30:])
    bag = tmp_path / "bag"
    rec = processes.start_python("rec", "roloma_planner.ros.nodes.recorder", str(bag))
    T = names.topics()
    assert processes.wait_for_line(rec, f"recording {T.odom}", 60), "\n".join(rec.lines[-30:])
    assert processes.wait_for_line(rec, f"recording {T.mode}", 30), "\n".join(rec.lines[-30:])

    node = rclpy.create_node("teleop_test", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    joy = node.create_publisher(Joy, T.joy, 10)
    vel = node.create_publisher(Twist, T.cmd_vel, 10)
    mode = node.create_client(SetBool, names.services().set_autonomous)
    assert mode.wait_for_service(timeout_sec=30.0)
    assert spin_until(ex, lambda: joy.get_subscription_count() and vel.get_subscription_count(), 30.0), \
        "the simulator does not subscribe to /joy and /cmd_vel"        # it hears both before anything is timed

    def publish_for(seconds: float, msg, pub):
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            pub.publish(msg)
            ex.spin_once(timeout_sec=0.05)

    def twist(vx=0.0, vy=0.0, wz=0.0):
        m = Twist()
        m.linear.x, m.linear.y, m.angular.z = vx, vy, wz
        return m

    forward = Joy()
    forward.axes = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]           # left stick up: vx (config/controller.yaml)
    forward.buttons = [0] * 8
    phases = {}

    def mark(name):
        phases[name] = time.time()          # the recorder stamps messages with the system clock

    mark("joy")
    publish_for(4.0, forward, joy)                         # walk forward by joystick
    publish_for(2.0, twist(), vel)                         # stop
    mark("cmd_vel")
    publish_for(4.0, twist(wz=0.3), vel)                   # turn in place by /cmd_vel (at 0.5 rad/s the trot
                                                           # once went unstable: issue 15's turn-in-place work)
    publish_for(1.0, twist(vx=float("nan")), vel)          # a rogue publisher: ignored
    publish_for(2.0, twist(), vel)
    # switch once the trot has come to a stand (its odometry at rest for 20 messages), in the simulator's time:
    # a wall-clock wait alone switched mid-stride on a loaded host, and the robot then stepped on in autonomous
    from nav_msgs.msg import Odometry

    speeds = []
    node.create_subscription(Odometry, T.odom, lambda m: speeds.append(
        math.hypot(m.twist.twist.linear.x, m.twist.twist.linear.y) + abs(m.twist.twist.angular.z)), 10)
    end = time.monotonic() + 30
    while time.monotonic() < end and not (len(speeds) >= 20 and max(speeds[-20:]) < 0.02):
        publish_for(0.1, twist(), vel)
    fut = mode.call_async(SetBool.Request(data=True))
    end = time.monotonic() + 10
    while not fut.done() and time.monotonic() < end:
        ex.spin_once(timeout_sec=0.05)
    assert fut.done() and fut.result().success, fut.result()
    mark("autonomous")
    publish_for(3.0, twist(vx=0.25), vel)                  # ignored in autonomous
    publish_for(3.0, forward, joy)
    mark("end")
    ex.shutdown()
    node.destroy_node()
    os.kill(rec.popen.pid, signal.SIGINT)
    assert rec.popen.wait(30) == 0
    assert sim.alive(), "simulator died:\n" + "\n".join(sim.lines[-30:])

    odom = [(t * 1e-9, m) for _, t, m in read_messages(bag, [T.odom])]
    modes = [(t * 1e-9, m.data) for _, t, m in read_messages(bag, [T.mode])]
    assert [m for _, m in modes][-1] == "autonomous"
    poses = np.array([[t, p.x, p.y, quaternion_yaw(o.x, o.y, o.z, o.w)]
                      for t, p, o in ((t, m.pose.pose.position, m.pose.pose.orientation) for t, m in odom)])

    def window(a, b):
        w = poses[(poses[:, 0] >= phases[a]) & (poses[:, 0] < phases[b])]
        assert len(w) > 10, (a, b, len(w))
        return w[-1, 1:3] - w[0, 1:3], abs(math.degrees(math.remainder(w[-1, 3] - w[0, 3], 2 * math.pi))), w

    (dx_joy, _), yaw_joy, _ = window("joy", "cmd_vel")
    step_turn, yaw_turn, _ = window("cmd_vel", "autonomous")
    phases["settled"] = phases["autonomous"] + 0.5
    _, yaw_auto, auto = window("settled", "end")
    spread = np.ptp(auto[:, 1:3], axis=0)
    print(f"teleop: /joy forward {dx_joy:.3f} m (turned {yaw_joy:.1f} deg); /cmd_vel turned {yaw_turn:.1f} deg "
          f"(moved {np.linalg.norm(step_turn):.3f} m); autonomous: moved {spread.max():.4f} m, {yaw_auto:.2f} deg")
    assert dx_joy > 0.10 and yaw_joy < 10.0                 # /joy walked it forward
    assert yaw_turn > 20.0                                  # /cmd_vel turned it (its drift is the gait's: printed)
    assert spread.max() < 0.02 and yaw_auto < 2.0           # both ignored in autonomous
    assert any("non-finite /cmd_vel" in line for line in sim.lines), "\n".join(sim.lines[-20:])
