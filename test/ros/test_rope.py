"""The rope and the bucket in the running system (issue 16, item 1): `roloma launch --headless --record` with the
bucket in front of the robot (the simulator's task pull_rope), the operator calls /roloma/pull_rope, the planner plans
from the robot's state and the bucket's motion-capture pose, the robot grasps the handle and steps back pulling it;
the bucket's rise, the grasp and no fall are read from the recording."""
import json

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_pull_rope_over_ros_lifts_the_bucket(tmp_path):
    from roloma_planner.ros.bag import read_messages
    from roloma_planner.ros.client import call_task
    from test.conftest import DOMAIN_ID
    from test.ros.launched import launched_system, stop, system_config_for

    bag = tmp_path / "bag"
    with launched_system(bag, "--config", system_config_for("pull_rope", tmp_path)) as launcher:
        res = call_task("pull_rope", rate_hz=20.0, wait=True, timeout=600, domain=DOMAIN_ID)
        assert stop(launcher) == 0, launcher.lines[-20:]
    assert res["success"], res
    o = res["outcome"]
    print(f"[rope over ROS] {o}")
    assert res["executed"] and o["done"], o
    recorded = [json.loads(m.data) for _, _, m in read_messages(bag, ["/roloma/task_outcome"])]
    mine = [r for r in recorded if r["trajectory_id"] == res["trajectory_id"]]
    assert mine, recorded
    r = mine[-1]
    assert r["done"] and r["grasped"] == "bucket" and not r["fell"], r
    assert r["lift_achieved_m"] >= 0.25, r
