"""The rope and the bucket (issue 16, items 1-2): pull_rope planned with the rope's tension in its dynamics, executed
in the simulator (the handle grasped, the bucket lifted on the rope over the pulley while the robot steps back), its
SUF dipping at the steps; and the incremental-weight test on the same plan."""
import numpy as np
import pytest

from roloma_planner.nlp.verify import check_trajectory, eom_residuals


@pytest.fixture(scope="module")
def rope_plan(robot):
    from roloma_planner.planner import plan

    res = plan("pull_rope", q_start=robot.q_standing, params={"rate_hz": 20.0})
    assert res.success, res.reason
    return res.trajectory


def the_load_is_in_the_dynamics(robot, tr) -> tuple[np.ndarray, int]:
    """A plan with a known load at the gripper (meta ee_load_n): zero before the grasp; Pinocchio's equations of
    motion hold with it and, without it, their base force rows miss exactly the load. Returns (load, grasp knot)."""
    load = np.asarray(tr.meta["ee_load_n"])
    grasp = int(round(tr.meta["execution"]["grasp_at_s"] / tr.h))
    assert np.all(load[:grasp] == 0.0)                                  # nothing pulls before the grasp
    c = check_trajectory(robot, tr)
    assert c["eom_rel"] < 1e-6 and c["ee_pos_err"] < 1e-4, c
    bare = type(tr)(tr.t, tr.q, tr.v, tr.tau, tr.lam, tr.stance, {k: v for k, v in tr.meta.items() if k != "ee_load_n"})
    miss = np.linalg.norm(eom_residuals(robot, bare)[:, :3], axis=1)      # base force rows (base frame)
    assert np.allclose(miss, np.linalg.norm(load, axis=1), rtol=1e-3, atol=1e-3)
    return load, grasp


def test_the_rope_tension_is_in_the_plans_dynamics(robot, rope_plan):
    load, grasp = the_load_is_in_the_dynamics(robot, rope_plan)
    weight = rope_plan.meta["task_params"]["bucket_mass"] * 9.81
    assert np.allclose(np.linalg.norm(load[grasp:], axis=1), weight, rtol=0.05)   # m (g + L̈), L̈ small
    assert np.all(load[grasp:, 2] > 0)                                  # towards the pulley, up and away


def lifted_in_the_simulator(plan, prop: str, min_rise_m: float) -> dict:
    """Execute a lifting plan in the simulator: done, `prop` grasped, no fall, risen >= min_rise_m [m] while held
    (measured). Returns the execution's metrics."""
    from roloma_sim.execute import execute_trajectory

    m = execute_trajectory(plan)
    o = m["outcome"]
    print(f"[{plan.meta['task']}] {prop} rose {100 * o['lift_achieved_m']:.1f} cm of {100 * o['lift_planned_m']:.1f} "
          f"cm planned, grasp {m['grasp']['message']}, EE error max {100 * m['ee_tracking_error_max_m']:.1f} cm, "
          f"foot slip {1e3 * m['foot_slip_max_m']:.1f} mm")
    assert o["done"], o["why_not"]
    assert o["grasped"] == prop and not m["fell"]
    assert o["lift_achieved_m"] >= min_rise_m
    return m


def test_bucket_lifted_while_stepping_back(robot, rope_plan):
    m = lifted_in_the_simulator(rope_plan, "bucket", 0.25)
    # it stepped back with the plan (measured in the simulator)
    assert m["base_position_final"][0] == pytest.approx(rope_plan.q[-1][0], abs=0.03)
    assert rope_plan.q[-1][0] < rope_plan.q[0][0] - 0.05


def test_the_suf_dips_at_every_step(robot, rope_plan):
    from roloma_planner.nlp.robustness import suf_profile

    s = suf_profile(robot, rope_plan).suf
    steps = rope_plan.meta["task_params"]["steps"]
    swing = np.zeros(s.size, dtype=bool)
    for st in steps:
        swing[st["start"]:st["end"]] = True
    grasp = int(round(rope_plan.meta["execution"]["grasp_at_s"] / rope_plan.h))
    support = ~swing
    support[:grasp] = False
    for st in steps:
        assert s[st["start"]:st["end"]].min() < s[support].mean(), st


def test_heavier_buckets_until_the_lift_fails(rope_plan):
    from roloma_sim.weight_test import run_weight_test

    rows = run_weight_test(rope_plan, start_kg=1.1, step_kg=1.0, max_trials=8)
    assert rows[0]["lifted"], rows[0]                  # the planned bucket
    assert not rows[-1]["lifted"] and rows[-1]["failure"] in ("fall", "foot slip", "torque saturation", "arm yields")
    rises = [r["lift_m"] for r in rows]
    assert all(a > b for a, b in zip(rises, rises[1:])), rises      # the heavier, the less it rises
    for r in rows:
        print(f"[weights] {r['mass_kg']:.1f} kg: {'lifted' if r['lifted'] else r['failure']}, rise "
              f"{100 * r['lift_m']:.1f} cm, gripper lag {100 * r['ee_lag_max_m']:.1f} cm")
