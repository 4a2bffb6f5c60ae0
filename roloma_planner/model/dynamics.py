"""Symbolic (CasADi SX) rigid-body dynamics and kinematics ported from Pinocchio's recursive algorithms.

The tree (parents, joint placements, joint axes, link inertias, armature, frames, gravity) is read from
the `pinocchio.Model`; the algorithms are re-implemented with CasADi SX so that the planner gets exact
symbolic expressions and derivatives (the pip `pin` wheel has no `pinocchio.casadi`).

Conventions (see `roloma_planner.model.mrp`):
- x_q (nx = nq − 1 = 24): [r (3, world, m), MRP σ (3, body -> world), joint angles (rad), Pinocchio order].
- v (nv = 24): base linear and angular velocity in the BODY frame (m/s, rad/s), then joint rates (rad/s).
  v̇ (24) likewise (m/s², rad/s²).
- λ (3 nc): world-frame 3-D forces [N] acting on the robot at the contact frame origins, in the order of
  `contact_frames` (default `robot.foot_frames`: LF, LH, RF, RH).
- τ_all (24) = M(q) v̇ + h(q, v) − Σ_k J_kᵀ λ_k: first 6 entries are the base wrench residual (force [N]
  and moment [N m] in the body frame; zero for a consistent motion), then the 18 joint torques [N m].
  Includes `model.armature[i] * v̇_i` like `pin.rnea` (Pinocchio 3+).
- Frame Jacobians are LOCAL_WORLD_ALIGNED (rows: linear velocity of the frame origin in world axes,
  then angular velocity in world axes), as `pin.getFrameJacobian(..., pin.LOCAL_WORLD_ALIGNED)`.

Supported joints: a root FreeFlyer (joint 1) and 1-DoF revolute (RX, RY, RZ, RevoluteUnaligned) or
prismatic (PX, PY, PZ, PrismaticUnaligned) joints.
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np
import pinocchio as pin

from roloma_planner.model import mrp

__all__ = ["SymbolicDynamics"]

_AXES = {"X": np.array([1.0, 0.0, 0.0]), "Y": np.array([0.0, 1.0, 0.0]), "Z": np.array([0.0, 0.0, 1.0])}


def _dm(a: np.ndarray) -> ca.DM:
    return ca.DM(np.asarray(a, dtype=float))


class _Joint:
    """Static data of one joint: kind ('freeflyer' | 'revolute' | 'prismatic'), axis, indices."""

    def __init__(self, model: pin.Model, i: int, zero_tol: float):
        jm = model.joints[i]
        name = jm.shortname()
        self.id = i
        self.name = model.names[i]
        self.parent = int(model.parents[i])
        self.idx_q = int(jm.idx_q)
        self.idx_v = int(jm.idx_v)
        self.idx_x = self.idx_q - 1 if i > 1 else 0          # x_q replaces the 4-quaternion by 3 MRPs
        self.axis = None
        self.aligned = None                                   # 0/1/2 for RX/RY/RZ, PX/PY/PZ
        if name == "JointModelFreeFlyer":
            self.kind = "freeflyer"
        elif name in ("JointModelRX", "JointModelRY", "JointModelRZ"):
            self.kind, self.aligned = "revolute", "XYZ".index(name[-1])
            self.axis = _AXES[name[-1]]
        elif name in ("JointModelPX", "JointModelPY", "JointModelPZ"):
            self.kind, self.aligned = "prismatic", "XYZ".index(name[-1])
            self.axis = _AXES[name[-1]]
        elif name == "JointModelRevoluteUnaligned":
            self.kind, self.axis = "revolute", np.asarray(jm.extract().axis, dtype=float).copy()
        elif name == "JointModelPrismaticUnaligned":
            self.kind, self.axis = "prismatic", np.asarray(jm.extract().axis, dtype=float).copy()
        else:
            raise NotImplementedError(f"joint '{self.name}' of type {name} is not supported by SymbolicDynamics")
        if (self.kind == "freeflyer") != (i == 1):
            raise NotImplementedError("SymbolicDynamics needs the free flyer as joint 1 and only there")
        M = model.jointPlacements[i]
        R = np.array(M.rotation, dtype=float)
        p = np.array(M.translation, dtype=float)
        if zero_tol > 0.0:
            R[np.abs(R) < zero_tol] = 0.0
            p[np.abs(p) < zero_tol] = 0.0
        self.R_p = R
        self.p_p = p
        self.identity_rot = np.array_equal(R, np.eye(3))
        Y = model.inertias[i]
        self.mass = float(Y.mass)
        self.com = np.array(Y.lever, dtype=float)
        self.I_c = np.array(Y.inertia, dtype=float)       # rotational inertia about the COM, joint axes
        self.armature = float(model.armature[self.idx_v]) if self.kind != "freeflyer" else 0.0
        self.armature_ff = np.array(model.armature[0:6], dtype=float) if self.kind == "freeflyer" else None


class _Ops:
    """Spatial algebra on 3-vectors (casadi SX column vectors) with constant numpy matrices/vectors.

    Motions are (v, ω) and forces (f, n) pairs of 3-vectors, both in the coordinates of one frame.
    """

    @staticmethod
    def const_mv(R: np.ndarray, x, transpose: bool = False):
        """R x or Rᵀ x for a constant matrix R (zeros and ±1 simplify away)."""
        A = R.T if transpose else R
        if np.array_equal(A, np.eye(3)):
            return x
        return ca.mtimes(_dm(A), x)

    @staticmethod
    def cross_const(p: np.ndarray, x):
        """p × x for a constant p."""
        if not p.any():
            return ca.SX.zeros(3, 1)
        return ca.mtimes(_dm(mrp.skew(p)), x)

    @staticmethod
    def rot_axis(j: _Joint, c, s, x, transpose: bool):
        """R_J x (or R_Jᵀ x) for the rotation by angle (c = cos q, s = sin q) about the joint axis."""
        if transpose:
            s = -s
        if j.aligned is not None:
            a = j.aligned
            b, d = (a + 1) % 3, (a + 2) % 3
            out = [None, None, None]
            out[a] = x[a]
            out[b] = c * x[b] - s * x[d]
            out[d] = s * x[b] + c * x[d]
            return ca.vertcat(*out)
        e = _dm(j.axis)
        return c * x + s * ca.mtimes(_dm(mrp.skew(j.axis)), x) + (1.0 - c) * ca.dot(e, x) * e

    @staticmethod
    def rot_axis_matrix(j: _Joint, c, s):
        """R_J as a 3x3 SX matrix."""
        if j.aligned is not None:
            a = j.aligned
            b, d = (a + 1) % 3, (a + 2) % 3
            R = ca.SX.eye(3)
            R[b, b] = c
            R[b, d] = -s
            R[d, b] = s
            R[d, d] = c
            return R
        e = _dm(j.axis)
        K = _dm(mrp.skew(j.axis))
        return c * ca.SX.eye(3) + s * K + (1.0 - c) * ca.mtimes(e, e.T)


class SymbolicDynamics:
    """CasADi SX inverse dynamics, forward kinematics and frame Jacobians of a free-floating robot.

    `robot` is a `RobotDescription` (or a bare `pinocchio.Model`, then `contact_frames` is required).
    `contact_frames`: frames where the 3-D world forces λ act (default `robot.foot_frames`).
    `zero_tol`: constant entries of joint placements below this magnitude are set to 0 (smaller graphs;
    URDF "rpy = π" placements carry ~5e-12 round-off); 0 keeps the model bit-exact.

    All `casadi.Function`s are built on first use and cached on the instance.
    """

    def __init__(self, robot, contact_frames: Sequence[str] | None = None, zero_tol: float = 0.0):
        self.robot = robot if hasattr(robot, "model") else None
        self.model: pin.Model = robot.model if hasattr(robot, "model") else robot
        m = self.model
        if m.njoints < 2 or m.joints[1].shortname() != "JointModelFreeFlyer":
            raise ValueError("SymbolicDynamics needs a model with a root FreeFlyer joint (joint 1)")
        self.nq = m.nq
        self.nx = m.nq - 1
        self.nv = m.nv
        self.joints = [None] + [_Joint(m, i, zero_tol) for i in range(1, m.njoints)]
        if contact_frames is None:
            if self.robot is None:
                raise ValueError("contact_frames is required when a bare pinocchio.Model is given")
            contact_frames = self.robot.foot_frames
        self.contact_frames: tuple[str, ...] = tuple(contact_frames)
        self._contact_ids = [self.frame_id(f) for f in self.contact_frames]
        self.nc = len(self.contact_frames)
        self.gravity = np.array(m.gravity.linear, dtype=float)
        self.gravity_ang = np.array(m.gravity.angular, dtype=float)
        self.zero_tol = zero_tol
        self._cache: dict = {}

    # ---- lookups -----------------------------------------------------------------------------------
    def frame_id(self, frame: str) -> int:
        """Pinocchio frame id; ValueError if unknown."""
        if self.robot is not None:
            return self.robot.frame_id(frame)
        if not self.model.existFrame(frame):
            raise ValueError(f"unknown frame '{frame}'")
        return self.model.getFrameId(frame)

    def with_contacts(self, contact_frames: Sequence[str]) -> "SymbolicDynamics":
        """A new instance with another contact set (own cache)."""
        return SymbolicDynamics(self.robot if self.robot is not None else self.model, contact_frames, self.zero_tol)

    # ---- symbolic building blocks (SX expressions) --------------------------------------------------
    def _joint_trig(self, j: _Joint, x_q):
        qi = x_q[j.idx_x]
        return qi, ca.cos(qi), ca.sin(qi)

    def _motion_inv(self, j: _Joint, x_q, vm, wm, trig, R_base=None):
        """X_i⁻¹ (v, ω): a parent-frame motion expressed in joint i's frame (X_i = X_placement X_J(q))."""
        w = _Ops.const_mv(j.R_p, wm, transpose=True)
        v = _Ops.const_mv(j.R_p, vm - _Ops.cross_const(j.p_p, wm), transpose=True)
        if j.kind == "freeflyer":
            r = x_q[0:3]
            return ca.mtimes(R_base.T, v - ca.cross(r, w)), ca.mtimes(R_base.T, w)
        qi, c, s = trig
        if j.kind == "revolute":
            return _Ops.rot_axis(j, c, s, v, True), _Ops.rot_axis(j, c, s, w, True)
        d = qi * _dm(j.axis)
        return v - ca.cross(d, w), w

    def _force_act(self, j: _Joint, x_q, f, n, trig, R_base=None):
        """X_i (f, n): a joint-i-frame force expressed in the parent frame."""
        if j.kind == "freeflyer":
            f2 = ca.mtimes(R_base, f)
            n2 = ca.mtimes(R_base, n) + ca.cross(x_q[0:3], f2)
        else:
            qi, c, s = trig
            if j.kind == "revolute":
                f2, n2 = _Ops.rot_axis(j, c, s, f, False), _Ops.rot_axis(j, c, s, n, False)
            else:
                f2, n2 = f, n + ca.cross(qi * _dm(j.axis), f)
        f3 = _Ops.const_mv(j.R_p, f2)
        n3 = _Ops.const_mv(j.R_p, n2) + _Ops.cross_const(j.p_p, f3)
        return f3, n3

    def _vec_inv(self, j: _Joint, x, trig, R_base=None):
        """Rotate a parent-frame free vector into joint i's axes: R_Jᵀ R_pᵀ x."""
        y = _Ops.const_mv(j.R_p, x, transpose=True)
        if j.kind == "freeflyer":
            return ca.mtimes(R_base.T, y)
        if j.kind == "revolute":
            _, c, s = trig
            return _Ops.rot_axis(j, c, s, y, True)
        return y

    def rnea_expr(self, x_q, v, vdot, lam):
        """SX expression of τ_all (nv) = M v̇ + h − Σ J_kᵀ λ_k (see module docstring)."""
        x_q, v, vdot, lam = self._as_sx(x_q, v, vdot, lam)
        joints = self.joints
        nj = len(joints)
        R_base = mrp.mrp_to_rot(x_q[3:6])
        trig = [None] * nj
        for j in joints[1:]:
            if j.kind != "freeflyer":
                trig[j.id] = self._joint_trig(j, x_q)
        # world contact forces rotated down the tree into the local frame of their parent joint
        fext = {}
        for cid, fid in enumerate(self._contact_ids):
            fr = self.model.frames[fid]
            chain = []
            k = fr.parentJoint
            while k > 0:
                chain.append(k)
                k = int(self.model.parents[k])
            lam_k = lam[3 * cid:3 * cid + 3]
            for k in reversed(chain):
                lam_k = self._vec_inv(joints[k], lam_k, trig[k], R_base)
            p = np.array(fr.placement.translation, dtype=float)
            n_k = _Ops.cross_const(p, lam_k)
            if fr.parentJoint in fext:
                f0, n0 = fext[fr.parentJoint]
                fext[fr.parentJoint] = (f0 + lam_k, n0 + n_k)
            else:
                fext[fr.parentJoint] = (lam_k, n_k)
        # forward pass: velocities and accelerations (gravity as a fictitious base acceleration)
        vel = [None] * nj
        acc = [None] * nj
        force = [None] * nj
        for j in joints[1:]:
            if j.kind == "freeflyer":
                a0 = (_dm(-self.gravity), _dm(-self.gravity_ang))
                av, aw = self._motion_inv(j, x_q, ca.SX(a0[0]), ca.SX(a0[1]), None, R_base)
                vv, vw = v[j.idx_v:j.idx_v + 3], v[j.idx_v + 3:j.idx_v + 6]
                av = av + vdot[j.idx_v:j.idx_v + 3]
                aw = aw + vdot[j.idx_v + 3:j.idx_v + 6]
            else:
                pv, pw = vel[j.parent]
                pav, paw = acc[j.parent]
                vv, vw = self._motion_inv(j, x_q, pv, pw, trig[j.id])
                av, aw = self._motion_inv(j, x_q, pav, paw, trig[j.id])
                qd, qdd = v[j.idx_v], vdot[j.idx_v]
                e = _dm(j.axis)
                if j.kind == "revolute":
                    vw = vw + qd * e
                    # a += S q̈ + v × (S q̇), S q̇ = (0, e q̇)
                    av = av + qd * ca.cross(vv, e)
                    aw = aw + qdd * e + qd * ca.cross(vw, e)
                else:
                    vv = vv + qd * e
                    av = av + qdd * e + qd * ca.cross(vw, e)
            vel[j.id] = (vv, vw)
            acc[j.id] = (av, aw)
            # body force f = I a + v ×* (I v) − f_ext
            mI = j.mass
            c = j.com
            Ic = _dm(j.I_c)
            fa = mI * (av - _Ops.cross_const(c, aw))
            na = ca.mtimes(Ic, aw) + _Ops.cross_const(c, fa)
            fv = mI * (vv - _Ops.cross_const(c, vw))
            nv_ = ca.mtimes(Ic, vw) + _Ops.cross_const(c, fv)
            f = fa + ca.cross(vw, fv)
            n = na + ca.cross(vw, nv_) + ca.cross(vv, fv)
            if j.id in fext:
                f = f - fext[j.id][0]
                n = n - fext[j.id][1]
            force[j.id] = [f, n]
        # backward pass
        tau = [None] * self.nv
        for j in reversed(joints[1:]):
            f, n = force[j.id]
            if j.kind == "freeflyer":
                t = ca.vertcat(f, n)
                for k in range(6):
                    tau[j.idx_v + k] = t[k] + j.armature_ff[k] * vdot[j.idx_v + k]
            else:
                e = _dm(j.axis)
                t = ca.dot(e, n) if j.kind == "revolute" else ca.dot(e, f)
                if j.armature != 0.0:
                    t = t + j.armature * vdot[j.idx_v]
                tau[j.idx_v] = t
            if j.parent > 0:
                f2, n2 = self._force_act(j, x_q, f, n, trig[j.id])
                force[j.parent][0] = force[j.parent][0] + f2
                force[j.parent][1] = force[j.parent][1] + n2
        return ca.vertcat(*tau)

    def joint_placements_expr(self, x_q, needed: set[int] | None = None):
        """World placements {joint id: (R_oi (3x3), p_oi (3))} as SX, for `needed` joints and ancestors."""
        (x_q,) = self._as_sx(x_q)
        if needed is None:
            needed = set(range(1, self.model.njoints))
        todo = set()
        for k in needed:
            while k > 0:
                todo.add(k)
                k = int(self.model.parents[k])
        out = {}
        for i in sorted(todo):
            j = self.joints[i]
            if j.kind == "freeflyer":
                R0 = mrp.mrp_to_rot(x_q[3:6])
                Rpar, ppar = ca.SX.eye(3), ca.SX.zeros(3, 1)
                RJ, pJ = R0, x_q[0:3]
            else:
                Rpar, ppar = out[j.parent]
                qi, c, s = self._joint_trig(j, x_q)
                if j.kind == "revolute":
                    RJ, pJ = _Ops.rot_axis_matrix(j, c, s), ca.SX.zeros(3, 1)
                else:
                    RJ, pJ = ca.SX.eye(3), qi * _dm(j.axis)
            Rp = ca.mtimes(Rpar, _dm(j.R_p)) if not j.identity_rot else Rpar
            p = ppar + ca.mtimes(Rpar, _dm(j.p_p))
            p = p + ca.mtimes(Rp, pJ)
            out[i] = (ca.mtimes(Rp, RJ), p)
        return out

    def frame_placement_expr(self, x_q, frame: str):
        """(p (3, world, m), R (3x3, frame -> world)) of `frame` as SX."""
        fr = self.model.frames[self.frame_id(frame)]
        i = fr.parentJoint
        if i == 0:
            M = fr.placement
            return _dm(M.translation), _dm(M.rotation)
        R, p = self.joint_placements_expr(x_q, {i})[i]
        Rf = np.array(fr.placement.rotation, dtype=float)
        pf = np.array(fr.placement.translation, dtype=float)
        return p + ca.mtimes(R, _dm(pf)), (ca.mtimes(R, _dm(Rf)) if not np.array_equal(Rf, np.eye(3)) else R)

    def frame_jacobian_expr(self, x_q, frame: str):
        """6 x nv LOCAL_WORLD_ALIGNED Jacobian of `frame` as SX (rows: world linear, world angular)."""
        (x_q,) = self._as_sx(x_q)
        fr = self.model.frames[self.frame_id(frame)]
        J = ca.SX.zeros(6, self.nv)
        i = fr.parentJoint
        if i == 0:
            return J
        pl = self.joint_placements_expr(x_q, {i})
        R, p = pl[i]
        pf = p + ca.mtimes(R, _dm(np.array(fr.placement.translation, dtype=float)))
        for k in pl:
            j = self.joints[k]
            Rk, pk = pl[k]
            if j.kind == "freeflyer":
                J[0:3, j.idx_v:j.idx_v + 3] = Rk
                J[0:3, j.idx_v + 3:j.idx_v + 6] = -ca.mtimes(mrp.skew(pf - pk), Rk)
                J[3:6, j.idx_v + 3:j.idx_v + 6] = Rk
            else:
                z = ca.mtimes(Rk, _dm(j.axis))
                if j.kind == "revolute":
                    J[0:3, j.idx_v] = ca.cross(z, pf - pk)
                    J[3:6, j.idx_v] = z
                else:
                    J[0:3, j.idx_v] = z
        return J

    # ---- casadi Functions (cached) -----------------------------------------------------------------
    @staticmethod
    def _as_sx(*args):
        """SX (or numeric) arguments as SX; MX callers should call the casadi Functions instead."""
        out = []
        for a in args:
            if isinstance(a, ca.MX):
                raise TypeError("SymbolicDynamics *_expr methods build SX graphs; call the casadi.Function "
                                "(e.g. .inverse_dynamics) with MX arguments instead")
            out.append(a if isinstance(a, ca.SX) else ca.SX(ca.DM(np.asarray(a, dtype=float)).reshape((-1, 1))))
        return out

    def _sym(self):
        return (ca.SX.sym("x_q", self.nx), ca.SX.sym("v", self.nv), ca.SX.sym("vdot", self.nv),
                ca.SX.sym("lam", 3 * self.nc))

    @property
    def inverse_dynamics(self) -> ca.Function:
        """(x_q[nx], v[nv], vdot[nv], lam[3 nc]) -> tau[nv] (= M v̇ + h − J_cᵀ λ; first 6: base residual)."""
        if "id" not in self._cache:
            xq, v, a, lam = self._sym()
            self._cache["id"] = ca.Function("inverse_dynamics", [xq, v, a, lam], [self.rnea_expr(xq, v, a, lam)],
                                            ["x_q", "v", "vdot", "lam"], ["tau"])
        return self._cache["id"]

    @property
    def inverse_dynamics_jacobian(self) -> ca.Function:
        """(x_q, v, vdot, lam) -> (tau[nv], d tau / d(x_q, v, vdot, lam) [nv x (nx + 2 nv + 3 nc)])."""
        if "id_jac" not in self._cache:
            xq, v, a, lam = self._sym()
            tau = self.rnea_expr(xq, v, a, lam)
            J = ca.jacobian(tau, ca.vertcat(xq, v, a, lam))
            self._cache["id_jac"] = ca.Function("inverse_dynamics_jacobian", [xq, v, a, lam], [tau, J],
                                                ["x_q", "v", "vdot", "lam"], ["tau", "jac"])
        return self._cache["id_jac"]

    @property
    def mass_matrix(self) -> ca.Function:
        """x_q -> M (nv x nv) [kg, kg m, kg m²], including armature."""
        if "M" not in self._cache:
            xq, v, a, lam = self._sym()
            tau = self.rnea_expr(xq, ca.SX.zeros(self.nv), a, ca.SX.zeros(3 * self.nc))
            self._cache["M"] = ca.Function("mass_matrix", [xq], [ca.jacobian(tau, a)], ["x_q"], ["M"])
        return self._cache["M"]

    @property
    def bias(self) -> ca.Function:
        """(x_q, v) -> h (nv): Coriolis, centrifugal and gravity terms [N, N m]."""
        if "h" not in self._cache:
            xq, v, a, lam = self._sym()
            tau = self.rnea_expr(xq, v, ca.SX.zeros(self.nv), ca.SX.zeros(3 * self.nc))
            self._cache["h"] = ca.Function("bias", [xq, v], [tau], ["x_q", "v"], ["h"])
        return self._cache["h"]

    def _fname(self, frame: str) -> str:
        return "".join(ch if ch.isalnum() else "_" for ch in frame)

    def frame_placement(self, frame: str) -> ca.Function:
        """x_q -> (p [3, world, m], R [3x3, frame -> world]) of `frame`."""
        key = ("placement", frame)
        if key not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            p, R = self.frame_placement_expr(xq, frame)
            self._cache[key] = ca.Function(f"frame_placement_{self._fname(frame)}", [xq], [p, R],
                                           ["x_q"], ["p", "R"])
        return self._cache[key]

    def frame_position(self, frame: str) -> ca.Function:
        """x_q -> p [3, world, m] of `frame`."""
        key = ("position", frame)
        if key not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            p, _ = self.frame_placement_expr(xq, frame)
            self._cache[key] = ca.Function(f"frame_position_{self._fname(frame)}", [xq], [p], ["x_q"], ["p"])
        return self._cache[key]

    def frame_jacobian(self, frame: str) -> ca.Function:
        """x_q -> J (6 x nv), LOCAL_WORLD_ALIGNED (world linear velocity of the origin; world angular)."""
        key = ("jacobian", frame)
        if key not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            self._cache[key] = ca.Function(f"frame_jacobian_{self._fname(frame)}", [xq],
                                           [self.frame_jacobian_expr(xq, frame)], ["x_q"], ["J"])
        return self._cache[key]

    @property
    def contact_positions(self) -> ca.Function:
        """x_q -> P (3 x nc): world positions [m] of the contact frames (columns in contact order)."""
        if "cpos" not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            P = ca.horzcat(*[self.frame_placement_expr(xq, f)[0] for f in self.contact_frames])
            self._cache["cpos"] = ca.Function("contact_positions", [xq], [P], ["x_q"], ["P"])
        return self._cache["cpos"]

    @property
    def contact_jacobian(self) -> ca.Function:
        """x_q -> J_c (3 nc x nv): stacked linear rows of the contact frames' LOCAL_WORLD_ALIGNED Jacobians."""
        if "cjac" not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            J = ca.vertcat(*[self.frame_jacobian_expr(xq, f)[0:3, :] for f in self.contact_frames])
            self._cache["cjac"] = ca.Function("contact_jacobian", [xq], [J], ["x_q"], ["J_c"])
        return self._cache["cjac"]

    @property
    def integrate(self) -> ca.Function:
        """(x_q, v_next, h [s]) -> x_q_next = x_q ⊕ h v_next (`mrp.integrate_xq`, semi-implicit Euler)."""
        if "int" not in self._cache:
            xq = ca.SX.sym("x_q", self.nx)
            v = ca.SX.sym("v_next", self.nv)
            h = ca.SX.sym("h")
            self._cache["int"] = ca.Function("integrate", [xq, v, h], [mrp.integrate_xq(xq, v, h)],
                                             ["x_q", "v_next", "h"], ["x_q_next"])
        return self._cache["int"]
