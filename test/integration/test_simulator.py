"""The MuJoCo simulator with the 400 Hz joint controller, props, modes and the teleop gait (no ROS)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from roloma_sim.control.reference import JointReferenceSample
from roloma_sim.execute import execute_trajectory
from roloma_sim.simulator import Simulator

pytestmark = pytest.mark.timeout(180)


@pytest.mark.parametrize("mode", ["autonomous", "teleop"])
def test_stands_ten_seconds(robot, mode):
    """Standing under the controller (arm up in autonomous, parked + gait in teleop): tilt < 1 deg,
    foot creep < 5 mm over 10 s of sim time."""
    sim = Simulator(robot, task="turn_wheel", mode=mode)
    tilt = 0.0
    for _ in range(20):
        sim.run(0.5)
        tilt = max(tilt, sim.base_tilt())
    q, _ = sim.robot_state()
    assert sim.t == pytest.approx(10.0, abs=0.01)
    assert math.degrees(tilt) < 1.0
    assert sim.foot_displacement() < 0.005 and sim.foot_slip() < 0.005
    assert abs(q[2] - robot.q_standing[2]) < 0.01
    assert not sim.fell and sim.mode == mode
    assert sim.controller.counters["ticks"] == pytest.approx(4000, abs=2)      # 400 Hz
    assert sim.controller.counters["rejected"] == 0


def test_planned_wheel_turn_through_reference_stream(robot, wheel_default_rate):
    res = execute_trajectory(wheel_default_rate, robot=robot)
    print({k: res[k] for k in ("prop_angle_change_deg", "ee_tracking_error_max_m", "foot_slip_max_m",
                               "base_tilt_max_deg", "real_time_factor")})
    assert res["grasp"]["ok"], res["grasp"]
    assert abs(res["prop_angle_change_rad"]) >= math.radians(330)
    assert res["prop_angle_change_rad"] < 0                        # clockwise seen from the robot
    assert not res["fell"] and res["base_tilt_max_deg"] < 5.0
    assert res["ee_tracking_error_max_m"] < 0.02
    assert res["foot_slip_max_m"] < 0.01
    assert res["references_rejected"] == 0 and res["samples_sent"] == int(wheel_default_rate.duration * 400) + 1


def test_joystick_moves_robot_in_teleop_only(robot):
    # teleop: the trot moves the base forward
    sim = Simulator(robot, task=None, mode="teleop")
    sim.run(0.8)                                 # into the walking stance
    x0 = sim.robot_state()[0][0]
    tilt = 0.0
    for _ in range(30):
        sim.submit_joy([0.0, 1.0, 0.0, 0.0], [0, 0])      # left stick forward (axis 1)
        sim.run(0.1)
        tilt = max(tilt, sim.base_tilt())
    q, _ = sim.robot_state()
    assert q[0] - x0 > 0.05, q[:3]
    assert math.degrees(tilt) < 10.0 and not sim.fell
    assert abs(q[2] - robot.q_standing[2]) < 0.05
    assert sim.modes.counters["joystick_accepted"] >= 30
    # autonomous: the same input is ignored (and counted), the robot stays put
    sim = Simulator(robot, task=None, mode="autonomous")
    sim.run(0.5)
    x0 = sim.robot_state()[0][:2]
    for _ in range(20):
        sim.submit_joy([0.0, 1.0, 0.0, 0.0], [0, 0])
        sim.run(0.1)
    assert np.linalg.norm(sim.robot_state()[0][:2] - x0) < 0.005
    assert sim.modes.counters["joystick_ignored"] == 20
    # a joystick button switches back to teleop
    sim.submit_joy([0.0, 0.0, 0.0, 0.0], [1, 0])
    sim.run(0.05)
    assert sim.mode == "teleop"


def _stand_sample(robot, sim, names=None, k=0):
    q = sim.controller.applied.q.copy()
    return JointReferenceSample(t=sim.t, names=list(names or robot.joint_names), position=q,
                                velocity=np.zeros(18), effort=sim.controller.applied.tau_ff.copy(),
                                index=k, count=100_000, trajectory_id="hold")


def test_nan_and_misnamed_references_rejected_robot_keeps_standing(robot):
    sim = Simulator(robot, task=None, mode="autonomous")
    bad = []

    def stream(s):
        k = s.ticks
        smp = _stand_sample(robot, s, k=k)
        if k % 40 == 10:
            smp.position = smp.position.copy()
            smp.position[k % 18] = math.nan
            bad.append(s.submit_reference(smp))
        elif k % 40 == 30:
            names = list(robot.joint_names)
            names[3] = "LH_HAA_typo"
            smp.names = names
            bad.append(s.submit_reference(smp))
        else:
            s.submit_reference(smp)

    sim.pre_tick_hooks.append(stream)
    sim.run(3.0)
    assert len(bad) >= 50 and not any(ok for ok, _ in bad)
    assert any("non-finite" in why for _, why in bad) and any("unknown joints" in why for _, why in bad)
    assert sim.counters["references_rejected"] == len(bad) == sim.controller.counters["rejected"]
    assert sim.controller.status == "tracking"           # the valid stream kept going
    assert np.all(np.isfinite(sim.controller.tau))
    assert math.degrees(sim.base_tilt()) < 1.0 and sim.foot_slip() < 0.005
    assert any("reference rejected" in msg for _, msg in sim.log)


def test_stream_stopping_mid_motion_leaves_robot_standing(robot, wheel_default_rate):
    jumps = []
    last = {}

    def watch(s):
        q = s.controller.applied.q
        if "q" in last:
            jumps.append(float(np.max(np.abs(q - last["q"]))))
        last["q"] = q.copy()

    res = execute_trajectory(wheel_default_rate, robot=robot, stop_at=2.0, settle=0.0, after=6.0, hooks=[watch])
    modes = [m[2] for m in res["modes"]]
    assert "teleop" in modes, res["modes"]             # failure -> back to teleop
    assert any("stream stopped" in m[3] for m in res["modes"])
    assert not res["fell"]
    assert res["controller"]["stand_blends"] == 1
    assert max(jumps) < 0.02, max(jumps)               # the reference never jumps
    q = np.asarray(res["base_position_final"])
    assert abs(q[2] - robot.q_standing[2]) < 0.03      # standing again (teleop stance, arm parked)


def test_props_grasp_release_and_mocap(robot):
    sim = Simulator(robot, task="pull_lever", mode="autonomous", mocap_noise=(0.002, 0.0))
    names = {i.name for i in sim.prop_infos}
    assert names == {"wheel", "lever", "gate", "bucket", "object"}
    ang = sim.prop_angles()
    assert ang["lever_hinge"] == pytest.approx(math.radians(60.0))
    mp = sim.mocap(noise=False)
    from roloma_planner.tasks import get_task

    t = get_task("pull_lever")
    target = t.default_target(robot, robot.q_standing, t.resolve_params({}))
    assert np.allclose(mp["lever"].position, target.translation, atol=1e-9)
    assert np.allclose(mp["lever"].base_position, target.translation - robot.q_standing[:3], atol=1e-3)
    noisy = sim.mocap()["lever"].position
    assert 0 < np.linalg.norm(noisy - target.translation) < 0.02
    # nothing within reach: grasp refused; the lever handle is 30+ cm from the parked/standing gripper
    ok, msg = sim.grasp(prop="lever")
    assert not ok and "cm from the gripper" in msg
    # the lever rests against its stop under its spring; the bucket hangs on its rope
    sim.run(1.0)
    assert sim.prop_angles()["lever_hinge"] == pytest.approx(math.radians(60.0), abs=0.01)
    bucket = sim.prop_positions()["bucket_bucket"]
    assert bucket[2] < 0.05
    d = sim.grasps.distances(sim.data)
    assert set(d) == {"wheel_grasp", "lever_grasp", "gate_grasp", "bucket_grasp", "object_grasp"}


def test_a_weld_grasp_holds_the_object_where_it_is(robot):
    """The weld attaches the object with its handle where it was grasped: its grasp site is 12 cm off the body's
    origin (a weld's anchor and relative pose refer to different bodies). pick_up's scene: the object in front, the
    wheel and the lever moved clear of it."""
    import mujoco

    sim = Simulator(robot, task="pick_up", mode="autonomous")
    m, data = sim.model, sim.data
    # put the handle 1 cm from the gripper; the constraint attaches it where it is (no jump of position or
    # orientation)
    a = m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]
    handle = m.site_pos[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "object_grasp")]
    assert np.linalg.norm(handle) > 0.1
    data.qpos[a:a + 3] = sim.ee_position() + [0.01, 0.0, 0.0] - handle    # the object upright (identity quat)
    data.qvel[m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, "object_free")]:][:6] = 0.0
    mujoco.mj_forward(m, data)
    ok, msg = sim.grasp(prop="object")
    assert ok and sim.grasps.active == "object_grasp", msg
    mujoco.mj_forward(m, data)
    eq = sim.grasps.points["object_grasp"]["eq"]
    rows = [i for i in range(data.nefc) if data.efc_type[i] == mujoco.mjtConstraint.mjCNSTR_EQUALITY
            and data.efc_id[i] == eq]
    assert np.allclose(data.efc_pos[rows], [-0.01, 0, 0, 0, 0, 0], atol=1e-5)   # the object moved a bit
    sim.run(0.5)
    assert sim.grasps.residual(data) < 0.005                 # held at the gripper
    assert sim.grasp()[0] is False                           # already holding
    assert sim.release()[0] and sim.grasps.active is None
    assert math.degrees(sim.base_tilt()) < 1.0


def test_snapshot_restore_is_deterministic(robot):
    sim = Simulator(robot, task=None, mode="teleop")
    sim.set_command(0.2, 0.0, 0.0)
    sim.run(1.0)
    snap = sim.snapshot()
    sim.set_command(0.2, 0.0, 0.0)
    sim.run(0.5)
    a = sim.robot_state()[0]
    sim.restore(snap)
    sim.set_command(0.2, 0.0, 0.0)
    sim.run(0.5)
    assert np.allclose(sim.robot_state()[0], a, atol=1e-9)


def test_push_is_applied_with_moment_correction(robot):
    sim = Simulator(robot, task=None, mode="autonomous")
    sim.run(0.2)
    sim.set_push(robot.ee_frame, np.array([0.0, 0.0, -30.0]))
    sim.step(1)
    b = sim._push["body"]
    F = sim.data.xfrc_applied[b, :3]
    M = sim.data.xfrc_applied[b, 3:]
    p = sim.ee_position()
    assert np.allclose(F, [0, 0, -30.0])
    assert np.allclose(M, np.cross(sim.data.site_xpos[sim.ee_site] - sim.data.xipos[b], F), atol=1e-6)
    sim.set_push(None, None)
    assert not sim.data.xfrc_applied.any()
    assert np.isfinite(p).all()
