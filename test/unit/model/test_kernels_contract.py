"""Contract of the CasADi kernels of roloma_planner.model.dynamics: each one against Pinocchio.

In the style of Crocoddyl's unittest/bindings/test_actions.py, the check is written once
(`test_kernel_matches_pinocchio`) and the kernels are a list of cases (name, builder, reference). A
builder makes the casadi.Function from a SymbolicDynamics; its inputs are fed by name from a random state
that holds the base in both conventions (Pinocchio's q with a quaternion, the planner's x_q with MRPs,
see roloma_planner.model.mrp); the reference computes the same outputs with Pinocchio at q.
`test_every_kernel_has_a_case` keeps the list complete when a kernel is added.
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.model import mrp
from roloma_planner.model.dynamics import SymbolicDynamics
from test.unit.model.pinocchio_reference import assert_close, fext_local, random_states

N_CONFIGS = 5
SEED = 2024
H = 0.02                      # [s] step of the integrate kernel
FRAMES = ("LF_FOOT", "LH_FOOT", "RF_FOOT", "RH_FOOT", "j2s6s200_end_effector", "base", "LF_THIGH", "j2s6s200_link_3",
          "imu_link", "root_joint")
NOT_KERNELS = {"frame_id", "with_contacts"}          # public lookups of SymbolicDynamics, no kernels


class Case(NamedTuple):
    name: str
    build: Callable[[SymbolicDynamics], ca.Function]
    reference: Callable[..., list]                     # (robot, state) -> the Function's outputs, in order
    covers: tuple[str, ...]                           # the SymbolicDynamics attributes the case exercises


# ---- Pinocchio at a state ---------------------------------------------------------------------------
def _kinematics(robot, q):
    """Model and data with joint placements, frame placements and joint Jacobians at q."""
    m = robot.model
    d = m.createData()
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    return m, d


def _frame_jacobian(robot, d, frame):
    return pin.getFrameJacobian(robot.model, d, robot.model.getFrameId(frame), pin.LOCAL_WORLD_ALIGNED)


def _dx_dtangent(d, x):
    """d x_q / d δ for q ⊕ δ (Pinocchio's tangent: base linear and angular velocity in the body frame):
    the world position moves by R δ_lin, the MRPs by B(σ) δ_ω (mrp.mrp_rate_matrix), joints by δ_joints."""
    T = np.eye(len(x))
    T[0:3, 0:3] = d.oMi[1].rotation
    T[3:6, 3:6] = mrp.mrp_rate_matrix(x[3:6])
    return T


def _inverse_dynamics(robot, s):
    m, d = _kinematics(robot, s["q"])
    return [pin.rnea(m, d, s["q"], s["v"], s["vdot"], fext_local(m, d, robot.foot_frames, s["lam"]))]


def _inverse_dynamics_via_jacobians(robot, s):
    """τ = rnea(q, v, v̇) − Σ_k J_kᵀ λ_k with the feet's LOCAL_WORLD_ALIGNED Jacobians."""
    m, d = _kinematics(robot, s["q"])
    tau = pin.rnea(m, m.createData(), s["q"], s["v"], s["vdot"]).copy()
    for k, f in enumerate(robot.foot_frames):
        tau -= _frame_jacobian(robot, d, f)[:3].T @ s["lam"][3 * k:3 * k + 3]
    return [tau]


def _inverse_dynamics_jacobian(robot, s):
    """(τ, ∂τ/∂(x_q, v, v̇, λ)) from Pinocchio's RNEA derivatives. Those hold the external forces fixed in
    their joints' frames; λ is fixed in the world, so each local force also turns with its joint
    (d f_loc = f_loc × ... = [f_loc]× ω_loc); the tangent is then mapped to x_q (`_dx_dtangent`)."""
    m, d = _kinematics(robot, s["q"])
    fext = fext_local(m, d, robot.foot_frames, s["lam"])
    d_rnea = m.createData()
    dtau_dq, dtau_dv, M = (np.array(a, copy=True) for a in pin.computeRNEADerivatives(m, d_rnea, s["q"], s["v"],
                                                                                         s["vdot"], fext))
    for k, name in enumerate(robot.foot_frames):
        fr = m.frames[m.getFrameId(name)]
        J = pin.getJointJacobian(m, d, fr.parentJoint, pin.LOCAL)
        f_loc = d.oMi[fr.parentJoint].rotation.T @ s["lam"][3 * k:3 * k + 3]
        df = mrp.skew(f_loc) @ J[3:]
        dtau_dq -= J.T @ np.vstack([df, mrp.skew(fr.placement.translation) @ df])
    dtau_dx = dtau_dq @ np.linalg.inv(_dx_dtangent(d, s["x_q"]))
    M = np.triu(M) + np.triu(M, 1).T
    Jc = np.vstack([_frame_jacobian(robot, d, f)[:3] for f in robot.foot_frames])
    return [_inverse_dynamics(robot, s)[0], np.hstack([dtau_dx, dtau_dv, M, -Jc.T])]


def _mass_matrix(robot, s):
    M = pin.crba(robot.model, robot.model.createData(), s["q"])
    return [np.triu(M) + np.triu(M, 1).T]


def _bias(robot, s):
    return [pin.nle(robot.model, robot.model.createData(), s["q"], s["v"])]


def _frame_placement(frame):
    def ref(robot, s):
        M = _kinematics(robot, s["q"])[1].oMf[robot.model.getFrameId(frame)]
        return [M.translation, M.rotation]
    return ref


def _frame_position(frame):
    return lambda robot, s: _frame_placement(frame)(robot, s)[:1]


def _frame_jacobian_ref(frame):
    return lambda robot, s: [_frame_jacobian(robot, _kinematics(robot, s["q"])[1], frame)]


def _contact_positions(robot, s):
    d = _kinematics(robot, s["q"])[1]
    return [np.column_stack([d.oMf[robot.model.getFrameId(f)].translation for f in robot.foot_frames])]


def _contact_jacobian(robot, s):
    d = _kinematics(robot, s["q"])[1]
    return [np.vstack([_frame_jacobian(robot, d, f)[:3] for f in robot.foot_frames])]


def _joint_placements_fn(sd):
    """joint_placements_expr as a Function: x_q -> the rotations and positions of joints 1.. in order."""
    x = ca.SX.sym("x_q", sd.nx)
    pl = sd.joint_placements_expr(x)
    return ca.Function("joint_placements", [x], [ca.vertcat(*[ca.vertcat(ca.vec(R), p) for R, p in pl.values()])],
                       ["x_q"], ["placements"])


def _joint_placements(robot, s):
    d = _kinematics(robot, s["q"])[1]
    return [np.concatenate([np.concatenate([d.oMi[i].rotation.ravel(order="F"), d.oMi[i].translation])
                            for i in range(1, robot.model.njoints)])]


def _integrate(robot, s):
    """Semi-implicit Euler in x_q: x_q + h (d x_q / d δ) v_next, the first-order step of pin.integrate."""
    d = _kinematics(robot, s["q"])[1]
    return [s["x_q"] + s["h"] * _dx_dtangent(d, s["x_q"]) @ s["v_next"]]


CASES = [
    Case("inverse_dynamics", lambda sd: sd.inverse_dynamics, _inverse_dynamics, ("inverse_dynamics", "rnea_expr")),
    Case("inverse_dynamics[J^T lam]", lambda sd: sd.inverse_dynamics, _inverse_dynamics_via_jacobians,
         ("inverse_dynamics",)),
    Case("inverse_dynamics_jacobian", lambda sd: sd.inverse_dynamics_jacobian, _inverse_dynamics_jacobian,
         ("inverse_dynamics_jacobian",)),
    Case("mass_matrix", lambda sd: sd.mass_matrix, _mass_matrix, ("mass_matrix",)),
    Case("bias", lambda sd: sd.bias, _bias, ("bias",)),
    *[Case(f"frame_placement[{f}]", lambda sd, f=f: sd.frame_placement(f), _frame_placement(f),
           ("frame_placement", "frame_placement_expr")) for f in FRAMES],
    *[Case(f"frame_position[{f}]", lambda sd, f=f: sd.frame_position(f), _frame_position(f), ("frame_position",))
      for f in FRAMES],
    *[Case(f"frame_jacobian[{f}]", lambda sd, f=f: sd.frame_jacobian(f), _frame_jacobian_ref(f),
           ("frame_jacobian", "frame_jacobian_expr")) for f in FRAMES],
    Case("contact_positions", lambda sd: sd.contact_positions, _contact_positions, ("contact_positions",)),
    Case("contact_jacobian", lambda sd: sd.contact_jacobian, _contact_jacobian, ("contact_jacobian",)),
    Case("joint_placements", _joint_placements_fn, _joint_placements, ("joint_placements_expr",)),
    Case("integrate", lambda sd: sd.integrate, _integrate, ("integrate",)),
]


@pytest.fixture(scope="module")
def states(robot):
    """Random states as dicts keyed by the kernels' input names (plus q, Pinocchio's configuration)."""
    return [dict(q=q, x_q=x, v=v, vdot=a, lam=lam, v_next=v, h=H)
            for q, x, v, a, lam in random_states(robot, n=N_CONFIGS, seed=SEED)]


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_kernel_matches_pinocchio(robot, sd, states, case):
    fn = case.build(sd)
    for i, s in enumerate(states):
        out = fn.call([s[name] for name in fn.name_in()])
        ref = case.reference(robot, s)
        assert len(out) == len(ref) == fn.n_out()
        for name, a, b in zip(fn.name_out(), out, ref):
            b = np.asarray(b, dtype=float)
            a = np.array(a).reshape(b.shape) if b.ndim > 1 else np.array(a).ravel()
            assert a.shape == b.shape, (name, a.shape, b.shape)
            assert_close(a, b, what=f"output {name!r} at state {i}: error")


def test_every_kernel_has_a_case():
    public = {n for n in dir(SymbolicDynamics) if not n.startswith("_")} - NOT_KERNELS
    covered = {attr for c in CASES for attr in c.covers}
    assert public <= covered, f"SymbolicDynamics kernels without a case: {sorted(public - covered)}"
