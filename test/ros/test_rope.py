"""The rope and the bucket in the running system (issue 16, item 1): `roloma launch --headless --record` with the
bucket in front of the robot (the simulator's task pull_rope), the operator calls /roloma/pull_rope, the planner plans
from the robot's state and the bucket's motion-capture pose, the robot grasps the handle and steps back pulling it;
the bucket's rise, the grasp and no fall are read from the recording."""
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_pull_rope_over_ros_lifts_the_bucket(tmp_path):
    from test.ros.launched import system_config_for, task_over_ros

    _, r, _ = task_over_ros(tmp_path, "pull_rope", system_config_for("pull_rope", tmp_path))
    assert r["done"] and r["grasped"] == "bucket" and not r["fell"], r
    assert r["lift_achieved_m"] >= 0.25, r
