"""The pure pieces of the simulator stack: joint controller, reference supervision, modes, joystick, gait IK."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from roloma_sim.control.reference import JointReferenceSample
from roloma_sim.control.controller import (BLEND_TO_STAND, HOLDING, STAND, TRACKING, TRANSITION, ControllerConfig,
                                   JointController, ReferenceRejected, StandFeedforward, make_controller,
                                   validate_sample)
from roloma_sim.control.gait import Command, TeleopGait, joy_to_command
from roloma_sim.control.modes import AUTONOMOUS, TELEOP, ModeManager
from roloma_sim.control.settings import Gait, Joystick, load_controller_settings
from roloma_planner.schema import load_typed

pytestmark = pytest.mark.timeout(90)


@pytest.fixture(scope="module")
def cfg(robot):
    return ControllerConfig.from_yaml(robot)


def _sample(robot, q, v=None, tau=None, names=None, t=0.0, index=0, count=0, tid="test"):
    n = len(robot.joint_names)
    return JointReferenceSample(t=t, names=list(names or robot.joint_names), position=np.asarray(q, float),
                                velocity=np.zeros(n) if v is None else np.asarray(v, float),
                                effort=np.zeros(n) if tau is None else np.asarray(tau, float),
                                index=index, count=count, trajectory_id=tid)


def _controller(robot, cfg, ff=False):
    c = JointController(cfg, robot.q_standing[7:], robot.arm_joint_indices,
                        StandFeedforward(robot) if ff else None, parked_q=robot.q_arm_parked)
    c.reset(robot.q_standing[7:])
    return c


def test_gains_from_yaml_per_group(robot, cfg):
    from roloma_planner.config import load_config

    raw = load_config("controller")
    i_kfe = robot.joint_names.index("RH_KFE")
    assert cfg.kp[i_kfe] == raw["gains"]["KFE"]["kp"] and cfg.kd[i_kfe] == raw["gains"]["KFE"]["kd"]
    j6 = robot.joint_names.index("j2s6s200_joint_6")
    assert cfg.kp[j6] == raw["gains"]["arm"]["kp"][5]
    assert np.all(cfg.kp > 0) and np.all(cfg.kd > 0)
    assert np.allclose(cfg.tau_max, robot.tau_max * raw.get("effort_limit_scale", 1.0))
    with pytest.raises(ValueError, match="unknown joint"):
        ControllerConfig.from_yaml(robot, {**raw, "gains": {**raw["gains"], "arm": {**raw["gains"]["arm"],
                                                                                     "joints": ["nope"] * 6}}})


def test_pd_law_and_effort_clamp(robot, cfg):
    c = _controller(robot, cfg)
    n = c.n
    rng = np.random.default_rng(0)
    q_ref = robot.q_standing[7:] + rng.uniform(-0.01, 0.01, n)
    v_ref = rng.uniform(-0.1, 0.1, n)
    ff = rng.uniform(-5, 5, n)
    assert c.set_reference(_sample(robot, q_ref, v_ref, ff), 0.0)
    q = robot.q_standing[7:].copy()
    v = rng.uniform(-0.05, 0.05, n)
    tau = c.update(0.0, q, v)
    expect = np.clip(ff + cfg.kp * (q_ref - q) + cfg.kd * (v_ref - v), -cfg.tau_max, cfg.tau_max)
    assert np.allclose(tau, expect)
    assert c.status == TRACKING
    # a large error saturates at the effort limits
    tau = c.update(0.0025, q - 0.14, v)          # within max_step of the reference: no transition
    assert np.all(np.abs(tau) <= cfg.tau_max + 1e-12)
    assert c.counters["saturated_ticks"] >= 1


def test_invalid_references_rejected_and_counted(robot, cfg):
    c = _controller(robot, cfg)
    q = robot.q_standing[7:].copy()
    bad_q = q.copy()
    bad_q[4] = math.nan
    cases = {
        "nan position": _sample(robot, bad_q),
        "nan effort": _sample(robot, q, tau=np.r_[np.zeros(17), np.inf]),
        "unknown name": _sample(robot, q, names=list(robot.joint_names[:-1]) + ["wrist_7"]),
        "duplicate name": _sample(robot, q, names=list(robot.joint_names[:-1]) + [robot.joint_names[0]]),
        "missing joints": _sample(robot, q[:12], v=np.zeros(12), tau=np.zeros(12), names=robot.joint_names[:12]),
        "length": _sample(robot, q, v=np.zeros(5)),
        "bounds": _sample(robot, q, v=np.full(18, 1e3)),
    }
    for k, (what, s) in enumerate(cases.items()):
        assert not c.set_reference(s, 0.0), what
        assert c.counters["rejected"] == k + 1
        assert c.last_rejection
    assert c.counters["accepted"] == 0
    assert "non-finite" in validate_error(cfg, cases["nan position"])
    assert "unknown joints" in validate_error(cfg, cases["unknown name"])
    tau = c.update(0.0, q, np.zeros(18))
    assert np.all(np.isfinite(tau)) and c.status == STAND
    assert np.allclose(c.applied.q, q)


def validate_error(cfg, s) -> str:
    with pytest.raises(ReferenceRejected) as e:
        validate_sample(s, cfg)
    return str(e.value)


def test_permuted_names_and_empty_arrays(robot, cfg):
    perm = np.random.default_rng(1).permutation(18)
    q = robot.q_standing[7:] + 0.01 * np.arange(18) / 18
    names = [robot.joint_names[i] for i in perm]
    s = JointReferenceSample(t=0.0, names=names, position=q[perm], velocity=[], effort=[])
    ref = validate_sample(s, cfg)
    assert np.allclose(ref.q, q) and np.all(ref.v == 0) and np.all(ref.tau_ff == 0)


def test_late_or_far_ahead_stamps_rejected(robot, cfg):
    s = _sample(robot, robot.q_standing[7:], t=1.0)
    with pytest.raises(ReferenceRejected, match="late"):
        validate_sample(s, cfg, now=1.0 + 1e-3)
    validate_sample(s, cfg, now=1.0)                      # on time
    validate_sample(s, cfg, now=1.0 - cfg.max_lead)       # as far ahead as allowed
    with pytest.raises(ReferenceRejected, match="ahead"):
        validate_sample(s, cfg, now=1.0 - cfg.max_lead - 0.01)
    c = _controller(robot, cfg)
    assert not c.set_reference(s, 1.5) and c.counters["late"] == 1


def test_samples_apply_at_their_stamp_not_on_arrival(robot, cfg):
    """One clock: a burst of samples sent ahead is applied one by one at their times; between two
    samples position and velocity are interpolated; out-of-order samples are refused; a new
    trajectory's first sample replaces what was buffered."""
    c = _controller(robot, cfg)
    q0 = robot.q_standing[7:].copy()
    period = 0.01                                          # samples every 10 ms, ticks every 2.5 ms
    t0 = 0.1
    qs = [q0 + 0.001 * k for k in range(20)]
    for k, qk in enumerate(qs):                           # all sent at t = 0, well ahead
        assert c.set_reference(_sample(robot, qk, np.full(18, 0.1), t=t0 + k * period, index=k, count=20), 0.0)
    assert c.buffered == 20
    seen = []
    for i in range(int(0.4 / cfg.dt)):
        t = i * cfg.dt
        c.update(t, c.applied.q, np.zeros(18))
        seen.append((t, c.applied.q[0] - q0[0], c.status))
    before = [d for t, d, _ in seen if t < t0 - 1e-9]
    assert before and all(abs(d) < 1e-12 for d in before)            # nothing before the first stamp
    for t, d, st in seen:
        if t0 <= t <= t0 + 19 * period:
            assert st == TRACKING
            assert d == pytest.approx(0.001 * (t - t0) / period, abs=1e-9)   # interpolated at the tick's time
    assert c.buffered == 0 and c.last_sample.index == 19
    assert c.set_reference(_sample(robot, q0, t=1.0, index=5, count=20), 0.5)
    assert c.buffered == 1
    assert not c.set_reference(_sample(robot, q0, t=0.9, index=6, count=20), 0.5)
    assert "out of order" in c.last_rejection
    assert c.set_reference(_sample(robot, q0, t=0.8, index=0, count=5, tid="other"), 0.5)
    assert c.buffered == 1                                # the new trajectory replaced the buffered sample


def test_stream_loss_holds_then_blends_to_stand_without_jumps(robot, cfg):
    c = _controller(robot, cfg)
    dt = cfg.dt
    q0 = robot.q_standing[7:].copy()
    legs = np.ones(18, bool)
    legs[robot.arm_joint_indices] = False
    # stream a slow motion (legs drifting, arm moving) for 0.5 s, then stop
    target = q0.copy()
    t = 0.0
    last_q = c.applied.q.copy()
    max_step = 0.0
    statuses = []
    for k in range(int(4.0 / dt)):
        t = k * dt
        if t < 0.5:
            qk = q0 + np.where(legs, 0.1, 0.3) * (t / 0.5)
            vk = np.where(legs, 0.1, 0.3) / 0.5
            target = qk
            c.set_reference(_sample(robot, qk, vk, t=t, index=k, count=10_000), t)
        c.update(t, c.applied.q, np.zeros(18))
        max_step = max(max_step, float(np.max(np.abs(c.applied.q - last_q))))
        last_q = c.applied.q.copy()
        statuses.append(c.status)
    assert TRACKING in statuses and HOLDING in statuses and BLEND_TO_STAND in statuses
    assert statuses[-1] == STAND
    i_hold = statuses.index(HOLDING)
    assert abs(i_hold * dt - (0.5 + cfg.hold_timeout)) < 3 * dt
    i_blend = statuses.index(BLEND_TO_STAND)
    assert abs(i_blend * dt - (0.5 + cfg.stand_timeout)) < 3 * dt
    # never a jump: per tick at most the stream's own step or the blend speed
    assert max_step < max(0.3 / 0.5 * dt, 1.875 * cfg.transition_speed * dt) * 1.5 + 1e-9, max_step
    # ends at the safe stand: legs standing, arm held where the stream stopped
    assert np.allclose(c.applied.q[legs], robot.q_standing[7:][legs], atol=1e-9)
    assert np.allclose(c.applied.q[~legs], target[~legs], atol=1e-9)
    assert np.all(c.applied.v == 0)
    assert c.counters["stand_blends"] == 1


def test_far_sample_is_reached_by_a_transition(robot, cfg):
    c = _controller(robot, cfg)
    dt = cfg.dt
    far = robot.q_standing[7:].copy()
    far[robot.arm_joint_indices[1]] += 0.8
    last = c.applied.q.copy()
    steps = []
    for k in range(int(5.0 / dt)):
        c.set_reference(_sample(robot, far, t=k * dt, index=k), k * dt)
        c.update(k * dt, c.applied.q, np.zeros(18))
        steps.append(float(np.max(np.abs(c.applied.q - last))))
        last = c.applied.q.copy()
        if k == 1:
            assert c.status == TRANSITION
    assert c.counters["transitions"] == 1
    assert max(steps) <= 1.875 * cfg.transition_speed * dt * 1.01
    assert c.status == TRACKING and np.allclose(c.applied.q, far)


def test_stand_feedforward_balances_gravity(robot):
    import pinocchio as pin

    ff = StandFeedforward(robot)
    q = robot.q_standing.copy()
    tau = ff(q[7:])
    m, d = robot.model, robot.model.createData()
    g = pin.computeGeneralizedGravity(m, d, q)
    assert np.all(np.isfinite(tau)) and np.linalg.norm(tau) > 10
    # legs carry the weight: knee torques large, consistent sign left/right
    assert np.all(np.abs(g[6:][robot.arm_joint_indices] - tau[robot.arm_joint_indices]) < 1e-9)
    c = make_controller(robot)
    assert np.allclose(c.applied.q, robot.q_arm_parked)


def test_mode_manager_rules():
    m = ModeManager(complete_after=0.3)
    assert m.mode == TELEOP
    assert m.accept_joystick()
    ok, _ = m.start_task("wheel", 1.0, count=10)
    assert ok and m.mode == AUTONOMOUS
    assert not m.accept_joystick() and m.counters["joystick_ignored"] == 1
    assert m.accept_reference(0, 10, "wheel", 1.0)[0]
    for i in range(10):
        m.on_applied(i, 10, "wheel", 1.0 + 0.0025 * i)
    assert m.update(1.1) is None and m.mode == AUTONOMOUS
    tr = m.update(1.0225 + 0.31)
    assert tr is not None and m.mode == TELEOP and m.last_task.outcome == "completed"
    # abort by a teleop request
    m.start_task("lever", 2.0)
    m.request(TELEOP, 2.5)
    assert m.mode == TELEOP and m.last_task.outcome == "aborted"
    # failure (fell) and a dying stream
    m.start_task("x", 3.0)
    m.on_applied(5, 100, "x", 3.1)
    assert m.update(3.2, stream_dead=True) is not None and m.last_task.outcome == "failed"
    m.request(AUTONOMOUS, 4.0)
    assert m.update(4.1, fallen=True) is not None and m.mode == TELEOP
    # references in teleop: index 0 starts a task, others are refused
    ok, why = m.accept_reference(7, 100, "y", 5.0)
    assert not ok and "teleop" in why and m.counters["references_refused"] == 1
    assert m.accept_reference(0, 100, "y", 5.0)[0] and m.mode == AUTONOMOUS and m.task.task_id == "y"
    strict = ModeManager(auto_start_on_reference=False)
    assert not strict.accept_reference(0, 10, "z", 0.0)[0]
    assert [t.new for t in m.history].count(AUTONOMOUS) >= 3
    assert m.summary()["tasks_completed"] == 1


def test_joystick_mapping():
    jcfg = load_typed(Joystick, {"axes": {"vx": {"axis": 1, "scale": 0.25}, "vy": {"axis": 0, "scale": 0.15},
                                          "yaw_rate": {"axis": 3, "scale": 0.5}}, "deadband": 0.1,
                                 "timeout": 0.5, "buttons": {}}, "joystick")
    c = joy_to_command([0.0, 1.0, 0.0, -1.0], jcfg)
    assert c.vx == pytest.approx(0.25) and c.yaw_rate == pytest.approx(-0.5) and c.vy == 0.0
    assert joy_to_command([0.05, 0.05, 0, 0.05], jcfg).is_zero()
    assert joy_to_command([math.nan, 2.0], jcfg).vx == pytest.approx(0.25)     # clipped, NaN ignored
    assert joy_to_command([], jcfg).is_zero()


def test_gait_ik_and_continuity(robot):
    gait_cfg = load_controller_settings().gait
    gait = TeleopGait(robot, dataclasses.replace(gait_cfg, period=0.5, duty=0.55), 0.5)
    q = robot.q_standing.copy()
    q[7:] = robot.q_arm_parked
    feet = gait._fk_feet(q[7:])
    guess = q[7:].copy()
    guess[:12] += 0.05
    gait.ik_iterations = 10
    sol = gait.ik(feet, guess)
    assert np.allclose(sol[:12], q[7:][:12], atol=1e-6)
    gait.ik_iterations = 2
    # activation from an arbitrary reference: the first output equals it (no jump)
    q_ref = q[7:].copy()
    q_ref[robot.arm_joint_indices] = robot.q_standing[7:][robot.arm_joint_indices]
    gait.activate(0.0, q, q_ref)
    ref = gait.update(0.0025, q, np.zeros(24), Command(0.2, 0, 0))
    assert np.max(np.abs(ref.q - q_ref)) < 0.01
    assert gait.busy                   # commands wait for the blend into the walking stance
    with pytest.raises(ValueError):
        load_typed(Gait, {**dataclasses.asdict(gait_cfg), "duty": 0.5}, "gait")


def test_gait_foot_targets_follow_the_terrain(robot):
    """On flat ground the targets are the level stance at base_height; on an 8° ramp each foot is at the surface's
    height under it relative to the desired base (base_height above the fitted plane, tilted with it): expressed in
    the world, the feet land on the ramp."""
    import math

    import pinocchio as pin

    from roloma_planner.model.terrain import Patch, Terrain

    gait = TeleopGait(robot, load_controller_settings().gait, 0.5)
    q = robot.standing(0.4, 0.0, 0.3)
    flat = gait.terrain_targets(q)
    assert np.allclose(flat[:, 2], -gait.base_height) and np.allclose(flat[:, :2], gait.p_h[:, :2])
    a = math.radians(8.0)
    R = np.array([[math.cos(a), 0.0, -math.sin(a)], [0.0, 1.0, 0.0], [math.sin(a), 0.0, math.cos(a)]])
    ramp = Terrain((Patch("r", np.zeros(3), R, (3.0, 3.0)),))
    gait.terrain = ramp
    qr = robot.standing_on(ramp, 0.4, 0.0, 0.3)
    t = gait.terrain_targets(qr)
    Rb = pin.Quaternion(qr[3:7]).toRotationMatrix()
    world = qr[:3] + t @ Rb.T                 # the base at the desired pose (standing_on puts it there)
    z, _ = ramp.under_feet(world)
    assert np.allclose(world[:, 2], z, atol=2e-3)
    assert math.degrees(math.acos(Rb[2, 2])) == pytest.approx(8.0, abs=1e-6)


def test_gait_attitude_feedback_rolls_the_base_back(robot):
    """A base measured rolled by φ (left side up) gets foot targets placed for a base rolled k_attitude φ the other
    way: the left feet higher in the base frame than the right by 2 w sin(k φ) (w: half the track), so the legs
    roll it back; without the feedback they are level. (At the desired attitude the feedback changes nothing:
    `test_gait_foot_targets_follow_the_terrain` runs with it on.)"""
    import dataclasses
    import math

    import pinocchio as pin

    cfg = load_controller_settings().gait
    phi = math.radians(3.0)
    q = robot.standing(0.0, 0.0, 0.0)
    q[3:7] = pin.Quaternion(pin.rpy.rpyToMatrix(phi, 0.0, 0.0)).coeffs()
    for k in (0.0, cfg.k_attitude):
        gait = TeleopGait(robot, dataclasses.replace(cfg, k_attitude=k), 0.5)
        t = gait.terrain_targets(q)
        left, right = gait.p_h[:, 1] > 0, gait.p_h[:, 1] < 0
        w = 0.5 * (gait.p_h[left, 1].mean() - gait.p_h[right, 1].mean())
        dz = t[left, 2].mean() - t[right, 2].mean()
        assert dz == pytest.approx(2 * w * math.sin(k * phi), rel=0.05, abs=1e-9)
    assert cfg.k_attitude > 0.0


def test_the_operators_stick():
    """Proportional towards the goal, clipped; facing: turn towards a far goal before walking, only forward."""
    import math

    from roloma_planner.operator import pose_error, stick_command

    assert stick_command((0, 0, 0), (0.05, 0.02, 0.1)) == pytest.approx((0.075, 0.03, 0.15))
    assert stick_command((0, 0, 0), (5.0, -5.0, 0.0)) == pytest.approx((0.2, -0.12, 0.0))
    vx, vy, w = stick_command((0, 0, 0), (0.0, 3.0, 0.0), face_beyond=0.3)        # goal to the left, far
    assert vy == 0.0 and vx == pytest.approx(0.0, abs=1e-12) and w == pytest.approx(0.4)   # turns first
    vx, vy, w = stick_command((0, 0, math.pi / 2), (0.0, 3.0, 0.0), face_beyond=0.3)  # now facing it
    assert vx == pytest.approx(0.2) and vy == 0.0 and w == pytest.approx(0.0, abs=1e-9)
    assert pose_error((1, 1, 0.1), (1, 2, -0.1)) == pytest.approx((1.0, 0.2))
