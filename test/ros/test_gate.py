"""The gate in the running system (issue 15, items 2-3): `roloma launch --headless --record` with the robot starting
on the ramp below the gate (the simulator's start_x / start_y), the operator calls /roloma/push_gate, the planner plans
from the robot's state on the simulator's terrain (/roloma/terrain) and the gate's motion-capture pose; the gate's
hinge angle is read from the recording (/roloma/prop_joints), the grasp and no fall from the task outcome."""
import math

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_push_gate_over_ros_opens_the_gate_from_the_ramp(tmp_path):
    from roloma_planner.cli.experiments import ramp_stance
    from roloma_planner.model.terrain import Terrain
    from roloma_planner.ros.bag import read_messages
    from test.ros.launched import system_config_for, task_over_ros

    RAMP_STANCE = ramp_stance()
    cfg = system_config_for(None, tmp_path, start_x=RAMP_STANCE[0], start_y=RAMP_STANCE[1])
    _, r, bag = task_over_ros(tmp_path, "push_gate", cfg)
    assert r["grasped"] == "gate" and not r["fell"], r
    # the terrain the planner planned on is in the recording: the ramp under the robot's start
    terrain = [Terrain.from_json(m.data) for _, _, m in read_messages(bag, ["/roloma/terrain"])]
    assert terrain and not terrain[0].is_flat
    assert math.degrees(math.acos(terrain[0].surface(RAMP_STANCE[0], RAMP_STANCE[1])[1][2])) == pytest.approx(8.0)
    # the gate's hinge angle from the recording: closed at the start, open >= 60 deg at the end
    angles = []
    for _, _, m in read_messages(bag, ["/roloma/prop_joints"]):
        angles.append(dict(zip(m.name, m.position))["gate_hinge"])
    print(f"[gate over ROS] hinge {math.degrees(angles[0]):.1f} deg at the start, {math.degrees(angles[-1]):.1f} at "
          "the end")
    assert abs(math.degrees(angles[0])) < 2.0
    assert math.degrees(angles[-1]) >= 60.0
