"""NLP 1: solutions checked independently with Pinocchio (EoM, contacts, friction, limits, task)."""
import math

import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.model.contacts import ContactSchedule
from roloma_planner.planner import plan
from roloma_planner.tasks import UnreachableTarget, get_task
from roloma_planner.trajectory import Trajectory
from roloma_planner.nlp.transcription import EndEffectorTarget, PlanningError, Problem, solve
from roloma_planner.requests import Pose
from roloma_planner.nlp.verify import check_trajectory, frame_positions
from test.integration.physics import assert_physical

pytestmark = pytest.mark.timeout(300)
RATE = 25.0     # Hz: 100 intervals over the 4 s tasks keeps the suite fast


def _target_frame(traj):
    p = traj.meta["task_params"]
    return np.array(p["target_position"]), np.array(p["target_rotation"])


def test_wheel_solution_is_physical_and_on_the_rim(robot, wheel_25hz):
    assert_physical(robot, wheel_25hz)
    c, R = _target_frame(wheel_25hz)
    r = wheel_25hz.meta["task_params"]["radius"]
    knots = [t["knot"] for t in wheel_25hz.meta["ee_targets"]]
    assert len(knots) > 0.6 * len(wheel_25hz.t)
    ee = frame_positions(robot, wheel_25hz, robot.ee_frame)[knots]
    local = (ee - c) @ R                               # wheel frame coordinates
    assert np.abs(local[:, 2]).max() < 1e-3            # in the wheel plane
    assert np.abs(np.linalg.norm(local[:, :2], axis=1) - r).max() < 1e-3   # on the rim
    # a full clockwise revolution: the unwrapped rim angle decreases by 2π
    ang = np.unwrap(np.arctan2(local[:, 1], local[:, 0]))
    assert ang[-1] - ang[0] == pytest.approx(-2 * math.pi, abs=1e-3)
    assert np.all(np.diff(ang) <= 1e-6)


def test_lever_solution_is_physical_and_on_the_arc(robot, lever_25hz):
    assert_physical(robot, lever_25hz)
    c, R = _target_frame(lever_25hz)
    p = lever_25hz.meta["task_params"]
    knots = [t["knot"] for t in lever_25hz.meta["ee_targets"]]
    ee = frame_positions(robot, lever_25hz, robot.ee_frame)[knots]
    local = (ee - c) @ R
    assert np.abs(local[:, 2]).max() < 1e-3
    assert np.abs(np.linalg.norm(local[:, :2], axis=1) - p["length"]).max() < 1e-3
    ang = np.degrees(np.arctan2(local[:, 1], local[:, 0]))
    assert ang[0] == pytest.approx(p["rest_angle_deg"], abs=0.2)
    assert ang[-1] == pytest.approx(p["final_angle_deg"], abs=0.2)


def test_swing_phase_zero_force_and_clearance(robot):
    q0 = robot.q_standing
    T, rate = 2.0, 25.0
    N = int(T * rate)
    rh = robot.legs.index("RH")
    sched = ContactSchedule.all_stance(N, robot.foot_positions(q0), robot.mu).with_swing(rh, 15, 35)
    ee = robot.frame_placement(q0, robot.ee_frame)
    targets = [EndEffectorTarget(k, ee.translation, 0.0) for k in range(1, N + 1)]
    res = solve(Problem(robot, q0, T, rate, sched, targets, "baseline"), progress=None)
    assert res.success, res.reason
    traj = res.trajectory
    chk = assert_physical(robot, traj)
    assert not traj.stance[15:35, rh].any() and traj.stance[:15, rh].all() and traj.stance[35:, rh].all()
    assert np.abs(traj.lam[15:35, rh]).max() == 0.0                      # zero force in swing
    assert traj.lam[15:35, [f for f in range(4) if f != rh]][..., 2].sum(axis=1).min() > 0.5 * robot.mass * 9.81
    z = frame_positions(robot, traj, robot.foot_frames[rh])[:, 2]
    assert z[25] >= 0.05 - 1e-6                                          # clear of the ground mid-swing
    assert z[16:35].min() > 0.0                                          # never below it
    assert np.abs(z[36:]).max() < 1e-3                                   # back on the ground
    assert chk["ee_pos_err"] < 1e-3


def test_unreachable_wheel_gives_clear_error(robot):
    far = Pose([3.0, 0.0, 0.7], [0.5, -0.5, -0.5, 0.5])
    with pytest.raises(UnreachableTarget, match="reaches"):
        plan("turn_wheel", target=far, progress=None)
    with pytest.raises(PlanningError, match="unknown task"):
        plan("open_door", progress=None)
    with pytest.raises(PlanningError, match="not unit"):
        plan("turn_wheel", target=Pose([0.9, 0, 0.7], [0, 0, 0, 2.0]), progress=None)
    with pytest.raises(PlanningError, match="NaN"):
        plan("turn_wheel", target=Pose([math.nan, 0, 0.7]), progress=None)


def test_failed_solve_returns_reason_and_last_iterate(robot):
    res = plan("turn_wheel", params={"rate_hz": 10.0}, progress=None, solver_options={"max_iter": 3})
    assert not res.success
    assert "Maximum_Iterations" in res.status and "did not converge" in res.reason
    assert res.trajectory is not None and res.iterations == 3


def test_trajectory_file_roundtrip_and_resampling(robot, wheel_25hz, tmp_path):
    path = wheel_25hz.save(tmp_path / "w.npz")
    raw = np.load(path)
    M, N = len(wheel_25hz.t), wheel_25hz.n_intervals
    assert raw["q"].shape == (M, 25) and raw["v"].shape == (M, 24) and raw["tau"].shape == (N, 18)
    assert raw["lam"].shape == (N, 4, 3) and raw["stance"].shape == (N, 4)
    back = Trajectory.load(path)
    np.testing.assert_array_equal(back.q, wheel_25hz.q)
    assert back.meta["task"] == "turn_wheel" and back.meta["rate_hz"] == RATE
    for key in ("mu", "tau_max", "armature", "task_params", "solver"):
        assert key in back.meta
    ref = wheel_25hz.resample(400.0)
    assert len(ref["t"]) == int(wheel_25hz.duration * 400) + 1
    # at the mesh points the references equal the transcription's states, torques are held
    step = int(400 / RATE)
    np.testing.assert_allclose(ref["q_joints"][::step], wheel_25hz.q[:, 7:], atol=1e-12)
    np.testing.assert_allclose(ref["tau"][:-1:step], wheel_25hz.tau, atol=1e-12)
    # in between, positions follow the semi-implicit Euler step q_{k+1} = q_k + h v_{k+1}
    i = 5 * step + step // 2
    np.testing.assert_allclose(ref["q_joints"][i], wheel_25hz.q[5, 7:] + 0.5 * wheel_25hz.h * wheel_25hz.v[6, 6:], atol=1e-9)
    with pytest.raises(ValueError, match="not a roloma trajectory"):
        np.savez(tmp_path / "bad.npz", x=np.zeros(3))
        Trajectory.load(tmp_path / "bad.npz")


def test_base_offset_changes_the_start_not_the_target(robot):
    task = get_task("turn_wheel")
    q0 = robot.standing(0.0, 0.0, 0.0)
    target = task.default_target(robot, q0, task.resolve_params({}))
    pose = Pose(target.translation, pin.Quaternion(target.rotation).coeffs())
    q1 = robot.standing(-0.05, 0.05, math.radians(10))
    pb = task.problem(robot, q1, pose, {"rate_hz": 10.0})
    first = pb.ee_targets[0].position
    assert np.linalg.norm(first - (target.translation + 0.15 * target.rotation[:, 1])) < 1e-9
    res = solve(pb, progress=None)
    assert res.success, res.reason
    assert check_trajectory(robot, res.trajectory)["eom_rel"] < 1e-6
