"""Independent checks of the SUF computation (`robustness`), used by the tests and the benchmarks.

Nothing in the planner calls this module. It answers the SUF question the brute-force way: for ONE
world direction u at one mesh point, the largest force α u on the origin of a frame that the robot can
reject with free changes Δλ of the stance-foot forces and Δτ of the torques, keeping v̇: the same
friction pyramids (incl. the normal row), torque limits and equations of motion as the SUF, as a
linear programme (HiGHS). The SUF, which rejects every direction with one affine response, is a lower
bound of min_u α(u); `direction_sweep` evaluates α over many directions (e.g. `fibonacci_sphere`).
Units: N, N m.
"""
from __future__ import annotations

import numpy as np

from roloma_planner.model.contacts import PYRAMID_ROWS, friction_pyramid
from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.robustness import VIOLATION_TOL, contact_params, frame_jacobians
from roloma_planner.trajectory import Trajectory


def fibonacci_sphere(n: int) -> np.ndarray:
    """(n, 3) unit vectors spread evenly over the sphere (golden-angle spiral)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def mesh_point_inputs(robot: RobotDescription, traj: Trajectory, k: int, mu=None):
    """(q, tau, lam, stance, normals, mu) of mesh point k as `robustness.suf_profile` uses them."""
    N = traj.n_intervals
    i = min(k, N - 1)
    normals, mus = contact_params(robot, traj, mu)
    return traj.q[k], traj.tau[i], traj.lam[i], traj.stance[i], normals[i], mus[i]


def direction_sweep_max_force(robot: RobotDescription, q, tau, lam, stance, frame, u, normals, mu,
                              tau_max=None, fixed_legs=()) -> float:
    """Largest α [N] such that the force α u (u a world direction) on the origin of `frame` is
    rejected at one mesh point with free Δλ (stance feet) and Δτ: same friction pyramids (incl. the
    normal row), torque limits and equations of motion with v̇ fixed. LP with HiGHS; 0 if the current
    state already violates a constraint or the LP is infeasible. `fixed_legs`: legs whose Δλ and Δτ
    are zero (a leg fault)."""
    return _sweep_lp(robot, q, tau, lam, stance, frame, normals, mu, tau_max, fixed_legs)(u)[0]


def direction_sweep_response(robot: RobotDescription, q, tau, lam, stance, frame, u, normals, mu,
                             tau_max=None) -> tuple[float, np.ndarray]:
    """(α, Δλ): `direction_sweep_max_force` and the response that resists α u: the stance feet's force changes
    (n_feet, 3) [N, world]."""
    return _sweep_lp(robot, q, tau, lam, stance, frame, normals, mu, tau_max)(u)


def direction_sweep(robot: RobotDescription, q, tau, lam, stance, frame, dirs, normals, mu,
                    tau_max=None, fixed_legs=()) -> np.ndarray:
    """`direction_sweep_max_force` for many directions (n, 3) at one mesh point (Jacobians once)."""
    solve = _sweep_lp(robot, q, tau, lam, stance, frame, normals, mu, tau_max, fixed_legs)
    return np.array([solve(u)[0] for u in np.asarray(dirs, dtype=float)])


def _sweep_lp(robot, q, tau, lam, stance, frame, normals, mu, tau_max=None, fixed_legs=()):
    """LP data for the direction sweep at one mesh point; returns a function u -> (max α, the response Δλ
    (n_feet, 3) [N] that resists α u).

    Variables z = [Δλ (3 per adaptable stance foot), Δτ (n_j), α]; equalities J_sᵀ Δλ + [0; Δτ]
    + J_eᵀ u α = 0 (all nv rows of the dynamics: Sᵀ Δτ + J_sᵀ Δλ + J_eᵀ f = 0), friction rows A (λ + Δλ) ≤ 0, bounds |τ + Δτ| ≤ τ_max."""
    from scipy.optimize import linprog

    tau = np.asarray(tau, dtype=float).reshape(-1)
    lam = np.asarray(lam, dtype=float).reshape(-1, 3)
    stance = np.asarray(stance, dtype=bool).reshape(-1)
    nf, nj, nv, nb = len(robot.legs), robot.nj, robot.nv, robot.n_base
    normals = np.broadcast_to(np.asarray(normals, dtype=float).reshape(-1, 3), (nf, 3))
    mus = np.broadcast_to(np.asarray(mu, dtype=float).reshape(-1), (nf,))
    tmax = np.asarray(robot.tau_max if tau_max is None else tau_max, dtype=float)
    Js, Je = frame_jacobians(robot, np.asarray(q, dtype=float), frame or robot.ee_frame)
    Js, Je = Js[0], Je[0]
    fixed_feet = {robot.legs.index(leg) for leg in fixed_legs}
    feet = [f for f in range(nf) if stance[f] and f not in fixed_feet]
    ns = len(feet)
    nz = 3 * ns + nj + 1
    Aeq0 = np.zeros((nv, nz))
    Aeq0[:, :3 * ns] = Js[feet].reshape(3 * ns, nv).T
    Aeq0[nb:, 3 * ns:3 * ns + nj] = np.eye(nj)
    A_ub, b_ub, ok = _sweep_friction_rows(lam, stance, feet, normals, mus, nz)
    ok = ok and not np.any(np.abs(tau) - tmax > VIOLATION_TOL)
    lo = np.minimum(-tmax - tau, 0.0)
    hi = np.maximum(tmax - tau, 0.0)
    bounds = [(None, None)] * (3 * ns) + [(lo[j], hi[j]) for j in range(nj)] + [(0.0, 1e6)]
    for j in (j for leg in fixed_legs for j in robot.leg_joint_indices(leg)):
        bounds[3 * ns + j] = (0.0, 0.0)
    c = np.zeros(nz)
    c[-1] = -1.0

    def solve(u: np.ndarray) -> tuple[float, np.ndarray]:
        dlam = np.zeros((nf, 3))
        if not ok:
            return 0.0, dlam
        u = np.asarray(u, dtype=float) / np.linalg.norm(u)
        Aeq = Aeq0.copy()
        Aeq[:, -1] = Je.T @ u
        res = linprog(c, A_ub=A_ub, b_ub=b_ub, A_eq=Aeq, b_eq=np.zeros(nv), bounds=bounds, method="highs")
        if res.status != 0:
            return 0.0, dlam
        dlam[feet] = res.x[:3 * ns].reshape(ns, 3)
        return float(res.x[-1]), dlam

    return solve


def _sweep_friction_rows(lam, stance, feet, normals, mus, nz: int):
    """(A_ub, b_ub, ok): the friction rows A Δλ_f ≤ −A λ_f (margins clamped at 0) of the adaptable feet
    `feet` over the LP variables (nz); ok is False if a stance foot's current force violates its pyramid."""
    A_ub, b_ub = [], []
    ok = True
    for f in range(len(stance)):
        if not stance[f]:
            continue
        Af = friction_pyramid(normals[f], float(mus[f]))
        marg = -Af @ lam[f]
        if np.any(marg < -VIOLATION_TOL):
            ok = False
        if f in feet:
            p = feet.index(f)
            row = np.zeros((PYRAMID_ROWS, nz))
            row[:, 3 * p:3 * p + 3] = Af
            A_ub.append(row)
            b_ub.append(np.maximum(marg, 0.0))
    A_ub = np.vstack(A_ub) if A_ub else np.zeros((0, nz))
    b_ub = np.concatenate(b_ub) if b_ub else np.zeros(0)
    return A_ub, b_ub, ok
