"""An upper bound on the exact SUF over every posture that keeps a plan's contacts, end-effector points and centre-
of-mass motion: how far a robust objective could raise the exact SUF with the footholds fixed (issue 14, item 2).

At a mesh point the exact SUF is the inradius of the forces f at the end effector that some admissible response
resists (`exact_suf`). Dropping the torque limits (any joint torques) leaves the whole-body wrench balance with the
feet's friction pyramids: forces λ'_i in the pyramids with

    Σ λ'_i + f = F,        Σ p_i × λ'_i + p_e × f = τ_O + (c − c_plan) × F

where p_i are the stance footholds, p_e the end-effector point the task fixes at that mesh point, F = Σ λ_i and
τ_O = Σ p_i × λ_i the plan's contact wrench (about the world origin; F = m (a_G − g)), and c the horizontal position
of the centre of mass, the trace the posture leaves when the centre of mass's acceleration and the angular momentum
rate are kept. At c = c_plan the set is exactly the exact SUF's with the torque limits lifted, so max_c r(c) bounds
the exact SUF of every such posture, the plan's own included. r is concave in c (the set is convex in (f, c), and a
convex combination of two balls inside two slices lies inside the combined slice): a derivative-free search over c
finds its maximum.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.exact_suf import FORCE_BOUND, SupportLP, inradius
from roloma_planner.nlp.robustness import suf_inputs
from roloma_planner.trajectory import Trajectory


@dataclass
class PostureBound:
    """Per analysed mesh point: the bound [N] and the centre of mass (x, y) [m, world] that attains it."""

    knots: np.ndarray          # (K,) mesh point indices
    t: np.ndarray              # (K,) [s]
    bound: np.ndarray          # (K,) [N] max over postures of the exact SUF (no torque limits, same CoM motion)
    com_xy: np.ndarray         # (K, 2) [m] the maximiser


def _skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


def _radius(feet_p, ee_p, A_feet, force, moment) -> float:
    """The inradius about the origin of the end-effector forces f balanced by stance forces in their pyramids with
    Σ λ' + f = force and Σ p × λ' + p_e × f = moment (world, about the origin) [N]."""
    ns = len(feet_p)
    n = 3 * ns + 3
    rows = [np.hstack([np.tile(np.eye(3), ns), np.eye(3)]),
            np.hstack([*[_skew(p) for p in feet_p], _skew(ee_p)])]
    rhs = np.concatenate([force, moment])
    for i, A in enumerate(A_feet):
        r = np.zeros((A.shape[0], n))
        r[:, 3 * i:3 * i + 3] = A
        rows.append(r)
    M = np.vstack(rows)
    nfr = M.shape[0] - 6
    lo = np.concatenate([rhs, np.full(nfr, -np.inf)])
    hi = np.concatenate([rhs, np.zeros(nfr)])
    col = np.full(n, np.inf)
    col[-3:] = FORCE_BOUND
    r, _, _ = inradius(SupportLP(M, lo, hi, -col, col))
    return r


def plan_wrench(robot: RobotDescription, traj: Trajectory, k: int, frame: str | None = None, inp=None):
    """(stance footholds, end-effector point, their pyramids, F, τ_O, c_plan) of mesh point k (world)."""
    import pinocchio as pin

    frame = frame or robot.ee_frame
    inp = inp if inp is not None else suf_inputs(robot, traj, frame)
    m, d = robot.model, robot.model.createData()
    pin.framesForwardKinematics(m, d, traj.q[k])
    feet = [f for f in range(len(robot.foot_frames)) if inp.stance[k, f]]
    feet_p = [d.oMf[robot.frame_id(robot.foot_frames[f])].translation.copy() for f in feet]
    lam = [np.asarray(inp.lam[k, f], float) for f in feet]
    force = np.sum(lam, axis=0)
    moment = np.sum([np.cross(p, f) for p, f in zip(feet_p, lam)], axis=0)
    return (feet_p, d.oMf[robot.frame_id(frame)].translation.copy(), [inp.A[k, f] for f in feet], force, moment,
            pin.centerOfMass(m, d, traj.q[k])[:2].copy())


def posture_bound(robot: RobotDescription, traj: Trajectory, frame: str | None = None, every: int = 5,
                  mu=None) -> PostureBound:
    """The bound at every `every`-th mesh point (and the last) of `traj` for a force at `frame` (default the end
    effector)."""
    from scipy.optimize import minimize

    frame = frame or robot.ee_frame
    inp = suf_inputs(robot, traj, frame, mu)
    M = traj.t.shape[0]
    knots = sorted(set(range(0, M, every)) | {M - 1})
    out_b, out_c = [], []
    for k in knots:
        feet_p, ee_p, A_feet, force, moment, c_plan = plan_wrench(robot, traj, k, frame, inp)

        def r_at(c):
            dc = np.array([c[0] - c_plan[0], c[1] - c_plan[1], 0.0])
            return _radius(feet_p, ee_p, A_feet, force, moment + np.cross(dc, force))

        r0 = r_at(c_plan)
        res = minimize(lambda c: -r_at(c), c_plan, method="Nelder-Mead",
                       options={"xatol": 1e-4, "fatol": 1e-3, "maxiter": 200, "initial_simplex":
                                np.array([c_plan, c_plan + [0.05, 0.0], c_plan + [0.0, 0.05]])})
        best, c_best = (-res.fun, res.x) if -res.fun > r0 else (r0, c_plan)
        out_b.append(best)
        out_c.append(c_best)
    knots = np.array(knots)
    return PostureBound(knots, traj.t[knots].copy(), np.array(out_b), np.array(out_c))
