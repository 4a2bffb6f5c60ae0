"""Test node: publishes a latched String once, JointReference at 200 Hz and SufProfile at 5 Hz."""
import rclpy
from rclpy.qos import DurabilityPolicy, QoSProfile
from roloma_msgs.msg import JointReference, SufProfile
from std_msgs.msg import String


def main():
    rclpy.init()
    node = rclpy.create_node("roloma_talker")
    latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    node.create_publisher(String, "/talker/mode", latched).publish(String(data="teleop"))
    ref_pub = node.create_publisher(JointReference, "/talker/reference", 100)
    suf_pub = node.create_publisher(SufProfile, "/talker/suf", 10)
    n = {"i": 0}

    def tick():
        m = JointReference(name=["a", "b"], position=[0.1 * n["i"], 0.0], velocity=[0.0, 0.0], effort=[1.0, 2.0],
                           index=n["i"], count=0, trajectory_id="t")
        m.header.stamp = node.get_clock().now().to_msg()
        ref_pub.publish(m)
        if n["i"] % 40 == 0:
            suf_pub.publish(SufProfile(frame="ee", time=[0.0, 1.0], suf=[50.0, 60.0], suf_min=50.0, suf_mean=55.0))
        n["i"] += 1

    node.create_timer(1 / 200.0, tick)
    node.get_logger().info("talker ready")
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
