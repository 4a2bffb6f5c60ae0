"""Test node: echoes every roloma_msgs type back, so a client can check a full round trip.

- service `echo_task` (TaskRequest): the response carries the request as JSON in `reason` and
  numbers derived from it, so the client can check each field arrived intact.
- service `echo_analyze` (AnalyzeTrajectory): returns a SufProfile built from the request.
- topics `suf_in` -> `suf_out` (SufProfile), `ref_in` -> `ref_out` (JointReference),
  `progress_in` -> `progress_out` (SolverProgress): republished unchanged.
"""
import json
import math

import rclpy
from rclpy.node import Node
from roloma_msgs.msg import JointReference, SolverProgress, SufProfile
from roloma_msgs.srv import AnalyzeTrajectory, TaskRequest


class Echo(Node):
    def __init__(self):
        super().__init__("roloma_echo")
        self.create_service(TaskRequest, "echo_task", self.on_task)
        self.create_service(AnalyzeTrajectory, "echo_analyze", self.on_analyze)
        for typ, name in ((SufProfile, "suf"), (JointReference, "ref"), (SolverProgress, "progress")):
            pub = self.create_publisher(typ, f"{name}_out", 10)
            self.create_subscription(typ, f"{name}_in", pub.publish, 10)
        self.get_logger().info("echo ready")

    def on_task(self, req, res):
        p, o = req.target_pose.position, req.target_pose.orientation
        res.success = req.execute
        res.reason = json.dumps({"task": req.task, "use_target_pose": req.use_target_pose,
                                 "pose": [p.x, p.y, p.z, o.x, o.y, o.z, o.w],
                                 "objective": req.objective, "params_json": req.params_json})
        res.trajectory_id = req.task + "-echo"
        res.solve_time_s = req.duration
        res.iterations = int(req.rate_hz)
        res.suf_min = p.x
        res.suf_mean = math.nan if req.objective == "none" else p.y
        res.duration = req.duration * 2
        return res

    def on_analyze(self, req, res):
        res.success = True
        res.reason = req.trajectory_path
        res.profile.frame = req.frame
        res.profile.trajectory_id = req.trajectory_path
        res.profile.time = [0.0, 0.5, 1.0]
        res.profile.suf = [10.0, 20.0, 30.0] if req.legs else [1.0]
        res.profile.binding = ["torque LF_KFE", "friction RH face 2", ""]
        res.profile.suf_min = min(res.profile.suf)
        res.profile.suf_mean = sum(res.profile.suf) / len(res.profile.suf)
        return res


def main():
    rclpy.init()
    node = Echo()
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
