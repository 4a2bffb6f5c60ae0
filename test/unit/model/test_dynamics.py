"""CasADi SX dynamics/kinematics against Pinocchio numerics, and the compiled (codegen) kernels."""
import json
import os
import subprocess
import sys
import textwrap

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.nlp import codegen
from roloma_planner.model.dynamics import SymbolicDynamics
from roloma_planner.model.mrp import integrate_xq, pin_q_to_xq
from test.conftest import REPO_ROOT
from test.unit.model.pinocchio_reference import assert_close, fext_local, random_states


def test_inverse_dynamics_matches_rnea(robot, sd):
    m = robot.model
    d = m.createData()
    ID = sd.inverse_dynamics
    assert ID.name() == "inverse_dynamics" and ID.name_in() == ["x_q", "v", "vdot", "lam"]
    assert ID.size1_out(0) == 24
    assert np.any(m.armature != 0.0)            # armature is part of the check
    errs = []
    for q, x, v, a, lam in random_states(robot):
        pin.forwardKinematics(m, d, q)
        tau_ref = pin.rnea(m, d, q, v, a, fext_local(m, d, robot.foot_frames, lam))
        tau = np.array(ID(x, v, a, lam)).ravel()
        errs.append(assert_close(tau, tau_ref))
        # same thing via LOCAL_WORLD_ALIGNED foot Jacobians
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        tau2 = pin.rnea(m, d, q, v, a).copy()
        for k, f in enumerate(robot.foot_frames):
            J = pin.getFrameJacobian(m, d, m.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3]
            tau2 -= J.T @ lam[3 * k:3 * k + 3]
        errs.append(assert_close(tau, tau2))
    print(f"ID max rel error {max(errs):.2e}")


def test_forward_kinematics_and_jacobians(robot, sd):
    m = robot.model
    d = m.createData()
    frames = list(robot.foot_frames) + [robot.ee_frame, "base", "LF_THIGH", "j2s6s200_link_3", "imu_link",
                                        "root_joint"]
    errs = [0.0, 0.0, 0.0]
    for q, x, *_ in random_states(robot):
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        for f in frames:
            fid = m.getFrameId(f)
            p, R = sd.frame_placement(f)(x)
            errs[0] = max(errs[0], assert_close(np.array(p).ravel(), d.oMf[fid].translation))
            errs[1] = max(errs[1], assert_close(np.array(R), d.oMf[fid].rotation))
            assert_close(np.array(sd.frame_position(f)(x)).ravel(), d.oMf[fid].translation)
            J_ref = pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)
            errs[2] = max(errs[2], assert_close(np.array(sd.frame_jacobian(f)(x)), J_ref))
        P = np.array(sd.contact_positions(x))
        Jc = np.array(sd.contact_jacobian(x))
        for k, f in enumerate(robot.foot_frames):
            fid = m.getFrameId(f)
            assert_close(P[:, k], d.oMf[fid].translation)
            assert_close(Jc[3 * k:3 * k + 3], pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED)[:3])
    print(f"FK pos {errs[0]:.2e} rot {errs[1]:.2e} jac {errs[2]:.2e}")
    assert sd.frame_placement(robot.ee_frame) is sd.frame_placement(robot.ee_frame)   # cached


def test_mass_matrix_bias_integrate(robot, sd):
    m = robot.model
    d = m.createData()
    for q, x, v, a, lam in random_states(robot, n=10):
        M_ref = pin.crba(m, d, q)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        assert_close(np.array(sd.mass_matrix(x)), M_ref)
        assert_close(np.array(sd.bias(x, v)).ravel(), pin.nle(m, d, q, v))
        np.testing.assert_allclose(np.array(sd.integrate(x, v, 0.02)).ravel(), integrate_xq(x, v, 0.02),
                                   atol=1e-15)


def test_id_jacobian_matches_finite_differences(robot, sd):
    f = sd.inverse_dynamics_jacobian
    q, x, v, a, lam = random_states(robot, n=1, seed=3)[0]
    tau, J = f(x, v, a, lam)
    J = np.array(J)
    z = np.concatenate([x, v, a, lam])
    n = [24, 24, 24, 12]

    def F(zz):
        parts = np.split(zz, np.cumsum(n)[:-1])
        return np.array(sd.inverse_dynamics(*parts)).ravel()

    eps = 1e-6
    Jfd = np.column_stack([(F(z + eps * e) - F(z - eps * e)) / (2 * eps) for e in np.eye(z.size)])
    assert_close(J, Jfd, tol=1e-6)
    assert_close(np.array(tau).ravel(), F(z), tol=1e-15)


def test_other_contact_set_and_errors(robot):
    frames = [robot.ee_frame, robot.foot_frames[0], "LH_SHANK"]
    sd2 = SymbolicDynamics(robot, contact_frames=frames)
    assert sd2.nc == 3 and sd2.inverse_dynamics.size1_in(3) == 9
    m = robot.model
    d = m.createData()
    rng = np.random.default_rng(5)
    for q, x, v, a, _ in random_states(robot, n=5):
        lam = rng.normal(size=9) * 50
        pin.forwardKinematics(m, d, q)
        assert_close(np.array(sd2.inverse_dynamics(x, v, a, lam)).ravel(),
               pin.rnea(m, d, q, v, a, fext_local(m, d, frames, lam)))
    with pytest.raises(ValueError):
        SymbolicDynamics(robot, contact_frames=["NO_SUCH_FOOT"])
    with pytest.raises(ValueError):
        sd2.frame_jacobian("no_such_frame")
    with pytest.raises(ValueError):
        sd2.frame_placement("no_such_frame")
    # expression builders: numeric arguments fold to constants, SX inline, MX is refused
    q, x, v, a, _ = random_states(robot, n=1)[0]
    lam = rng.normal(size=9)
    ref = np.array(sd2.inverse_dynamics(x, v, a, lam)).ravel()
    np.testing.assert_allclose(np.array(ca.evalf(sd2.rnea_expr(x, v, a, lam))).ravel(), ref, rtol=1e-14, atol=1e-12)
    with pytest.raises(TypeError):
        sd2.rnea_expr(ca.MX.sym("x", 24), v, a, lam)
    np.testing.assert_allclose(np.array(sd2.inverse_dynamics(ca.DM(x), v, a, lam)).ravel(), ref)
    xm = ca.MX.sym("x", 24)
    f_mx = ca.Function("f", [xm], [sd2.inverse_dynamics(xm, v, a, lam)])    # MX call of the SX Function
    np.testing.assert_allclose(np.array(f_mx(x)).ravel(), ref, rtol=1e-14, atol=1e-12)
    assert sd2.with_contacts(robot.foot_frames).nc == 4


def _toy_model():
    """Free flyer + RevoluteUnaligned / PrismaticUnaligned / PY / RZ chain with random data."""
    rng = np.random.default_rng(11)
    pin.seed(11)
    m = pin.Model()
    parent = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Random(), "root")
    m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
    joints = [pin.JointModelRevoluteUnaligned(rng.normal(size=3) / 1.7),
              pin.JointModelPrismaticUnaligned(rng.normal(size=3) / 1.3), pin.JointModelPY(), pin.JointModelRZ(),
              pin.JointModelRX()]
    ids = []
    for k, jm in enumerate(joints):
        ax = getattr(jm, "axis", None)
        if ax is not None:
            jm.axis = ax / np.linalg.norm(ax)
        parent = m.addJoint(parent if k != 4 else 1, jm, pin.SE3.Random(), f"j{k}")
        m.appendBodyToJoint(parent, pin.Inertia.Random(), pin.SE3.Identity())
        ids.append(parent)
    for k, jid in enumerate(ids):
        m.addFrame(pin.Frame(f"tip{k}", jid, pin.SE3.Random(), pin.FrameType.OP_FRAME))
    m.armature[6:] = rng.uniform(0.0, 0.1, m.nv - 6)
    m.gravity = pin.Motion(np.array([0.3, -0.2, -9.7]), np.zeros(3))
    return m


def test_unaligned_and_prismatic_joints():
    m = _toy_model()
    d = m.createData()
    frames = [f"tip{k}" for k in range(5)]
    sd = SymbolicDynamics(m, contact_frames=frames[1:4])
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq))
        q[3:7] = rng.normal(size=4)
        q[3:7] /= np.linalg.norm(q[3:7])
        x = pin_q_to_xq(q)
        v, a, lam = rng.normal(size=m.nv), rng.normal(size=m.nv), rng.normal(size=9) * 10
        pin.computeJointJacobians(m, d, q)
        pin.framesForwardKinematics(m, d, q)
        assert_close(np.array(sd.inverse_dynamics(x, v, a, lam)).ravel(),
               pin.rnea(m, d, q, v, a, fext_local(m, d, frames[1:4], lam)))
        for f in frames:
            fid = m.getFrameId(f)
            p, R = sd.frame_placement(f)(x)
            assert_close(np.array(p).ravel(), d.oMf[fid].translation)
            assert_close(np.array(R), d.oMf[fid].rotation)
            assert_close(np.array(sd.frame_jacobian(f)(x)), pin.getFrameJacobian(m, d, fid, pin.LOCAL_WORLD_ALIGNED))
    with pytest.raises(ValueError):
        SymbolicDynamics(m)                                    # bare model: contact frames required


def test_unsupported_joint_raises():
    m = pin.Model()
    j = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    m.addJoint(j, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(NotImplementedError):
        SymbolicDynamics(m, contact_frames=[])


def test_graph_sizes(sd):
    assert sd.inverse_dynamics.n_instructions() < 6000
    assert sd.inverse_dynamics_jacobian.n_instructions() < 60000


# ---- code generation -------------------------------------------------------------------------------

def test_codegen_matches_and_is_cached(robot, sd, tmp_path, monkeypatch):
    monkeypatch.setenv("ROLOMA_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("ROLOMA_NO_CODEGEN", raising=False)
    before = dict(codegen.compile_stats)
    fc = codegen.compile_function(sd.inverse_dynamics)
    assert codegen.compile_stats["compiled"] == before["compiled"] + 1
    assert fc.class_name() == "External" and fc is not sd.inverse_dynamics
    libs = list((tmp_path / "codegen").glob("inverse_dynamics_*.so"))
    assert len(libs) == 1
    mtime = libs[0].stat().st_mtime_ns
    err = 0.0
    for q, x, v, a, lam in random_states(robot, n=10):
        ref = np.array(sd.inverse_dynamics(x, v, a, lam)).ravel()
        err = max(err, assert_close(np.array(fc(x, v, a, lam)).ravel(), ref, tol=1e-12))
    print(f"codegen vs SX max rel error {err:.2e}")
    # second call: loaded from the cache, no recompilation
    fc2 = codegen.compile_function(sd.inverse_dynamics)
    assert codegen.compile_stats["compiled"] == before["compiled"] + 1
    assert codegen.compile_stats["loaded"] == before["loaded"] + 1
    assert libs[0].stat().st_mtime_ns == mtime
    assert list((tmp_path / "codegen").glob("*.so")) == libs
    x0 = random_states(robot, n=1)[0]
    np.testing.assert_array_equal(np.array(fc2(*x0[1:])), np.array(fc(*x0[1:])))


def test_codegen_disabled_and_failure(sd, tmp_path, monkeypatch):
    monkeypatch.setenv("ROLOMA_CACHE_DIR", str(tmp_path))
    fn = sd.frame_position("LF_FOOT")
    monkeypatch.setenv("ROLOMA_NO_CODEGEN", "1")
    assert codegen.compile_function(fn) is fn
    monkeypatch.delenv("ROLOMA_NO_CODEGEN")
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.warns(RuntimeWarning, match="codegen"):
        assert codegen.compile_function(fn) is fn
    assert not list((tmp_path / "codegen").glob("*.so"))
    assert not [p for p in (tmp_path / "codegen").iterdir() if p.is_dir()]     # temp dirs cleaned


def test_codegen_concurrent_processes(tmp_path):
    """Two processes compiling the same kernel at once: one compile, one library, both load it."""
    script = textwrap.dedent("""
        import json
        from roloma_planner.model.robot import load_robot
        from roloma_planner.model.dynamics import SymbolicDynamics
        from roloma_planner.nlp import codegen
        f = codegen.compile_function(SymbolicDynamics(load_robot()).frame_position("RH_FOOT"))
        print(json.dumps({"stats": codegen.compile_stats, "p": [float(x) for x in f([0.0] * 24).full().ravel()]}))
    """)
    env = dict(os.environ, ROLOMA_CACHE_DIR=str(tmp_path))
    env.pop("ROLOMA_NO_CODEGEN", None)
    procs = [subprocess.Popen([sys.executable, "-c", script], env=env, stdout=subprocess.PIPE, text=True,
                              cwd=REPO_ROOT) for _ in range(2)]
    outs = [json.loads(p.communicate(timeout=120)[0].strip().splitlines()[-1]) for p in procs]
    assert all(p.returncode == 0 for p in procs)
    assert sum(o["stats"]["compiled"] for o in outs) == 1
    assert outs[0]["p"] == outs[1]["p"]
    assert len(list((tmp_path / "codegen").glob("frame_position_RH_FOOT_*.so"))) == 1
