"""Task problems posed without solving: the contact schedules and end-effector targets of raise_foot
(one foot swings) and pull_rope (a crawl, one foot at a time, pulling backwards)."""
import numpy as np

from roloma_planner.tasks.pull_rope import PullRope
from roloma_planner.tasks.raise_foot import RaiseFoot


def test_raise_foot_and_pull_rope_schedules(robot):
    pb = RaiseFoot().problem(robot, robot.q_standing, params={"rate_hz": 20.0})
    k0, k1 = pb.task_params["swing_intervals"]
    st = pb.schedule.stance()
    rh = robot.legs.index("RH")
    assert (k0, k1) == (20, 36) and not st[k0:k1, rh].any() and st[:, [0, 1, 2]].all()
    assert all(np.allclose(t.position, pb.ee_targets[0].position) for t in pb.ee_targets)

    pb = PullRope().problem(robot, robot.q_standing, params={"rate_hz": 20.0})
    st = pb.schedule.stance()
    assert st.sum(axis=1).min() == 3                                   # one foot at a time
    steps = pb.task_params["steps"]
    assert [s["leg"] for s in steps] == ["RH", "RF", "LH", "LF"]
    feet0 = robot.foot_positions(robot.q_standing)
    for s in steps:
        assert not st[s["start"]:s["end"], s["foot"]].any()
        shift = np.asarray(s["foothold"]) - feet0[s["foot"]]
        np.testing.assert_allclose(shift, [-pb.task_params["step_length"], 0.0, 0.0], atol=1e-12)
    pts = np.array([t.position for t in pb.ee_targets])
    d = pts[-1] - pts[0]
    np.testing.assert_allclose(d, [-pb.task_params["pull_distance"], 0.0, 0.0], atol=1e-9)   # pulled backwards
    assert np.all(np.diff(pts[:, 0]) <= 1e-12)


def test_pick_up_lifts_straight_up_with_the_objects_weight(robot):
    import pytest

    from roloma_planner.nlp.transcription import PlanningError
    from roloma_planner.tasks.pick_up import PickUp

    pb = PickUp().problem(robot, robot.q_standing, params={"rate_hz": 20.0, "object_mass": 2.0})
    p = pb.task_params
    pts = np.array([t.position for t in sorted(pb.ee_targets, key=lambda t: t.knot)])
    np.testing.assert_allclose(pts[0], p["target_position"], atol=1e-12)             # the handle on the floor
    np.testing.assert_allclose(pts[-1] - pts[0], [0.0, 0.0, p["lift_height"]], atol=1e-12)
    assert pb.schedule.stance().all()                                                # four feet down throughout
    k0 = min(t.knot for t in pb.ee_targets)
    assert np.all(pb.ee_load[:k0] == 0.0) and np.allclose(pb.ee_load[k0:, :2], 0.0)
    assert pb.ee_load[k0, 2] == pytest.approx(-2.0 * 9.81, rel=1e-3)               # at rest at the grasp: m g
    with pytest.raises(PlanningError, match="lift_height"):
        PickUp().problem(robot, robot.q_standing, params={"lift_height": 1.5})
    with pytest.raises(PlanningError, match="object_mass"):
        PickUp().problem(robot, robot.q_standing, params={"object_mass": -1.0})
