"""The gate pushed open while standing on the ramp (issue 15, items 2-3): the robot starts on the 8° ramp below the
gate (`Simulator(start_pose=...)`: the base tilted with it, each foot on the surface under it), stands there without
creeping, the planner plans push_gate from the settled state on the simulator's terrain (each foot's friction
pyramid turned to the ramp's normal) and the gate's motion-capture pose; executed, the gate opens >= 60°."""
import math

import numpy as np
import pytest

from roloma_planner.cli.experiments import ramp_stance

RAMP_STANCE = ramp_stance()          # push_gate's station, 0.95 m up the default layout's ramp
from roloma_planner.nlp.verify import check_trajectory


@pytest.fixture(scope="module")
def on_ramp(robot):
    from roloma_sim.simulator import Simulator

    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=RAMP_STANCE)     # as the running system
    sim.run(2.0)
    return sim


def test_the_robot_stands_on_the_ramp_without_creeping(robot, on_ramp):
    sim = on_ramp
    feet = sim.foot_positions()
    z, n = sim.terrain.under_feet(feet)
    assert np.all(np.degrees(np.arccos(n[:, 2])) == pytest.approx(8.0, abs=1e-6))    # all four on the ramp
    q0, _ = sim.robot_state()
    sim.run(3.0)
    q1, _ = sim.robot_state()
    print(f"[gate] on the ramp: base moved {1e3 * np.linalg.norm(q1[:3] - q0[:3]):.1f} mm in 3 s, tilt "
          f"{math.degrees(sim.base_tilt()):.1f} deg")
    assert np.linalg.norm(q1[:3] - q0[:3]) < 0.005 and not sim.fell
    assert math.degrees(sim.base_tilt()) == pytest.approx(8.0, abs=1.0)


def test_push_the_gate_open_standing_on_the_ramp(robot, on_ramp):
    from roloma_planner.nlp.robustness import suf_profile
    from roloma_planner.nlp.transcription import PlanningError
    from roloma_planner.planner import plan
    from roloma_planner.requests import Pose
    from roloma_sim.execute import execute_trajectory

    sim = on_ramp
    q, _ = sim.robot_state()
    mp = sim.mocap(noise=False)["gate"]
    target = Pose(np.asarray(mp.position), np.asarray(mp.quaternion))
    with pytest.raises(PlanningError, match="ground's surface"):              # flat ground assumed: refused
        plan("push_gate", q_start=q, target=target, params={"rate_hz": 20.0}, progress=None)
    res = plan("push_gate", q_start=q, target=target, params={"rate_hz": 20.0}, progress=None, terrain=sim.terrain)
    assert res.success, res.reason
    tr = res.trajectory
    ramp_n = sim.terrain.surface(RAMP_STANCE[0], RAMP_STANCE[1])[1]
    assert np.allclose([p["normal"] for p in tr.meta["stance_phases"]], ramp_n)   # the pyramids turned to the ramp
    c = check_trajectory(robot, tr)
    assert c["eom_rel"] < 1e-6 and c["friction_viol"] <= 1e-6 and c["stance_drift"] < 1e-6, c
    # the contact forces lean with the ramp: each stance foot's force makes < atan(mu) with the ramp's normal,
    # not with the vertical (a flat-ground pyramid would allow what the ramp's does not)
    n = sim.terrain.under_feet(robot.foot_positions(tr.q[0]))[1]
    lam = tr.lam
    cos = np.einsum("kfi,fi->kf", lam, n) / np.maximum(np.linalg.norm(lam, axis=2), 1e-9)
    assert np.all(cos >= 1.0 / math.sqrt(1.0 + robot.mu ** 2) - 1e-6)
    s = suf_profile(robot, tr)
    print(f"[gate] SUF mean {s.suf_mean:.1f} N, min {s.suf_min:.1f} N")
    assert np.all(np.isfinite(s.suf)) and s.suf_min > 0
    m = execute_trajectory(tr, sim=sim)
    o = m["outcome"]
    opened = math.degrees(o["prop_motion_achieved_rad"])
    print(f"[gate] opened {opened:.1f} deg of {tr.meta['task_params']['open_angle_deg']:.0f} planned, grasp "
          f"{m['grasp']['message']}, EE error max {100 * m['ee_tracking_error_max_m']:.1f} cm, foot slip "
          f"{1e3 * m['foot_slip_max_m']:.1f} mm")
    assert o["done"], o["why_not"]
    assert o["grasped"] == "gate" and not m["fell"]
    assert opened >= 60.0
    assert math.degrees(sim.prop_angles()["gate_hinge"]) >= 60.0              # and it stays open after the release
