"""Picking an object up in the running system (issue 15, item 4): `roloma launch --headless --record` with the object
on the floor in front of the robot (the simulator's task pick_up), the operator calls /roloma/pick_up, the planner
plans from the robot's state and the object's motion-capture pose; the object's rise is read from the recording of its
motion-capture pose, the grasp and no fall from the task outcome."""
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_pick_up_over_ros_lifts_the_object(tmp_path):
    from roloma_planner.ros.bag import read_messages
    from test.ros.launched import system_config_for, task_over_ros

    _, r, bag = task_over_ros(tmp_path, "pick_up", system_config_for("pick_up", tmp_path))
    assert r["grasped"] == "object" and not r["fell"], r
    # the object's height from its motion-capture pose (the handle): on the floor, then at least 0.3 m higher
    z = [m.pose.position.z for _, _, m in read_messages(bag, ["/roloma/mocap/object/pose"])]
    assert len(z) > 100
    print(f"[pick_up over ROS] handle height {z[0]:.3f} m at the start, {max(z):.3f} m at most")
    assert z[0] == pytest.approx(0.2, abs=0.01)
    assert max(z) - z[0] >= 0.3
