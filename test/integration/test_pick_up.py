"""Picking an object up from the floor (issue 15, item 4; the paper's Fig. 5a): pick_up planned with the object's
weight in its dynamics, executed in the simulator (the handle grasped on the floor, the object lifted >= 0.3 m), and
the paper's leg-fault analysis on it (Fig. 5b)."""
import numpy as np
import pytest



@pytest.fixture(scope="module")
def pick_plan(robot):
    from roloma_planner.planner import plan

    res = plan("pick_up", q_start=robot.q_standing, params={"rate_hz": 20.0})
    assert res.success, res.reason
    return res.trajectory


def test_the_objects_weight_is_in_the_plans_dynamics(robot, pick_plan):
    from test.integration.test_rope_and_bucket import the_load_is_in_the_dynamics

    tr = pick_plan
    load, grasp = the_load_is_in_the_dynamics(robot, tr)
    weight = tr.meta["task_params"]["object_mass"] * 9.81
    assert np.all(load[grasp:, 2] < 0) and np.allclose(load[grasp:, :2], 0.0)   # straight down: lifted vertically
    assert np.allclose(-load[grasp:, 2], weight, rtol=0.2)               # m (g + z̈)
    assert np.mean(-load[grasp:, 2]) == pytest.approx(weight, rel=0.02)  # z̈ averages out over a rest-to-rest lift
    # the gripper goes down to the handle on the floor, then up by the lift height
    ee = np.array([robot.frame_placement(q, robot.ee_frame).translation for q in tr.q])
    target = np.asarray(tr.meta["task_params"]["target_position"])
    assert ee[grasp] == pytest.approx(target, abs=1e-4) and target[2] == pytest.approx(0.2)
    assert ee[-1][2] - ee[grasp][2] == pytest.approx(tr.meta["task_params"]["lift_height"], abs=1e-4)


def test_the_object_is_lifted_in_the_simulator(robot, pick_plan):
    from test.integration.test_rope_and_bucket import lifted_in_the_simulator

    m = lifted_in_the_simulator(pick_plan, "object", 0.3)
    assert m["ee_tracking_error_max_m"] < 0.05


def test_leg_faults_lower_the_suf_of_the_pick_up(robot):
    """Fig. 5b: with any one leg's torques at their limits and its force on the cone's boundary the SUF is lower, at
    every mesh point never above the full robot's, and the legs differ (the front legs carry the reach)."""
    from roloma_planner.cli.experiments import pick_up

    e = pick_up(rate_hz=20.0, robot=robot, execute=False)
    m = e.metrics
    assert set(m["legs"]) == set(robot.legs)
    for leg, lm in m["legs"].items():
        assert lm["never_above_full"], leg
        assert lm["decrease_pct"] > 5.0, (leg, lm)
    assert m["weakest_leg"] in ("LF", "RF")
    assert min(lm["decrease_pct"] for lm in m["legs"].values()) < max(lm["decrease_pct"] for lm in m["legs"].values()) - 5
