"""The terrain the planner stands on (roloma_planner.model.terrain) and standing on it (RobotDescription.standing_on);
a task posed on a ramp turns each foot's friction pyramid to the surface under it."""
import math

import numpy as np
import pytest

from roloma_planner.model.terrain import Patch, Terrain, stance_error


def _ramp(deg: float = 8.0) -> Terrain:
    a = math.radians(deg)
    R = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]])
    ramp = Patch("ramp", np.array([0.7 * math.cos(a), 0.0, 0.7 * math.sin(a)]), R, (0.7, 0.5))
    top = 1.4 * math.sin(a)
    landing = Patch("landing", np.array([1.4 * math.cos(a) + 0.4, 0.0, top]), np.eye(3), (0.4, 0.5))
    return Terrain((ramp, landing))


def test_surface_heights_and_normals():
    t = _ramp()
    z, n = t.surface(0.5, 0.0)
    assert z == pytest.approx(0.5 * math.tan(math.radians(8.0)))
    assert math.degrees(math.acos(n[2])) == pytest.approx(8.0) and n[0] < 0          # tilted back, uphill along +x
    assert t.surface(1.6, 0.2)[0] == pytest.approx(1.4 * math.sin(math.radians(8.0)))   # the landing
    assert t.surface(0.5, 0.7) == (0.0, pytest.approx(np.array([0.0, 0.0, 1.0])))      # beside it: the ground
    assert t.surface(-0.1, 0.0)[0] == 0.0
    assert Terrain.flat().is_flat and not t.is_flat


def test_json_round_trip_and_malformed_text():
    t = _ramp()
    back = Terrain.from_json(t.to_json())
    for x, y in ((0.3, 0.1), (1.6, -0.2), (3.0, 0.0)):
        assert back.surface(x, y)[0] == pytest.approx(t.surface(x, y)[0])
    for bad in ("", "[1, 2]", '{"patches": [{"name": "a"}]}', '{"ground_height": "NaN"}',
                '{"patches": [{"name": "a", "centre": [0, 0, 0], "rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]],'
                ' "half_size": [1, 1]}]}'):
        with pytest.raises(ValueError, match="terrain"):
            Terrain.from_json(bad)


def test_standing_on_a_ramp(robot):
    t = _ramp()
    q = robot.standing_on(t, 0.7, 0.0, 0.0)
    assert q[:2] == pytest.approx([0.7, 0.0])
    feet = robot.foot_positions(q)
    assert abs(stance_error(t, feet)[1]) < 1e-6                     # every foot on the surface under it
    import pinocchio as pin

    Rb = pin.Quaternion(q[3:7]).toRotationMatrix()
    assert math.degrees(math.acos(Rb[2, 2])) == pytest.approx(8.0, abs=1e-6)            # the base tilted with it
    assert np.allclose(robot.standing_on(Terrain.flat()), robot.q_standing, atol=1e-9)


def test_a_task_on_the_ramp_turns_the_friction_pyramids(robot):
    from roloma_planner.nlp.transcription import PlanningError
    from roloma_planner.tasks import get_task

    t = _ramp()
    q = robot.standing_on(t, 0.7, 0.0, 0.0)
    pb = get_task("reach_point").problem(robot, q, params={"rate_hz": 20.0}, terrain=t)
    normals = np.array([p.normal for p in pb.schedule.phases])
    assert np.allclose(normals, t.surface(0.5, 0.0)[1])             # all four feet on the ramp's face
    with pytest.raises(PlanningError, match=r"foot is \+\d+\.\d cm from the ground's surface"):
        get_task("reach_point").problem(robot, q, params={"rate_hz": 20.0})      # flat ground assumed: refused
