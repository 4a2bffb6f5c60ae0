"""What a joint-space PD controller holds: its quasi-static response to a force at a frame, and the largest force
along a direction before that response breaks a contact or a torque limit.

The SUFs (`robustness`, `exact_suf`) assume the robot answers a push with a chosen response (the paper's gain K̄,
or the best of all admissible ones). A robot under the feed-forward + PD joint controller (`roloma_sim.control`)
has no choice: held at rest, its joints act as springs of stiffness kp [N m/rad] about their references, the
stance feet stay where they are, and the push is balanced by whatever contact forces that deflection produces.
Linearised about a mesh point at rest (q, τ, λ in equilibrium), for a force f [N, world] at `frame`'s origin:

    (H + Sᵀ K_p S) Δq − J_sᵀ Δλ = J_eᵀ f,     J_s Δq = 0,     Δτ = −K_p S Δq

with H = ∂/∂q (g(q) − J_s(q)ᵀ λ) (gravity and the contact forces' geometric stiffness, Pinocchio, central
differences in the tangent space), J_s the stance feet's and J_e the frame's LOCAL_WORLD_ALIGNED translation
Jacobians, Δq in Pinocchio's tangent space (base twist in the base frame). Δq, Δλ and Δτ are linear in f; the
capacity along a unit direction d is the largest s with λ + s Δλ inside every stance foot's friction cone (circular,
μ, as the simulator's elliptic cones) and |τ + s Δτ| <= τ_max: the onset of slip, lift-off or saturation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from roloma_planner.model.robot import RobotDescription

FD_STEP = 1e-6          # [rad or m] central-difference step of the stiffness H


@dataclass
class PdResponse:
    """The response to a unit force along `direction` (world): per newton."""

    direction: np.ndarray      # (3,) unit, world
    dq: np.ndarray             # (nv,) tangent-space deflection [m or rad per N]
    dlam: np.ndarray           # (n_feet, 3) world contact force change [N per N] (zero on swing feet)
    dtau: np.ndarray           # (nj,) joint torque change [N m per N]
    dframe: np.ndarray         # (3,) the frame origin's displacement [m per N, world]


def _static_residual(robot: RobotDescription, data, q: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """g(q) − Σ_i J_i(q)ᵀ λ_i (nv): the generalised gravity less the contact forces' generalised force."""
    import pinocchio as pin

    m = robot.model
    g = pin.computeGeneralizedGravity(m, data, q).copy()
    pin.computeJointJacobians(m, data, q)
    pin.framesForwardKinematics(m, data, q)
    for i, f in enumerate(robot.foot_frames):
        if np.any(lam[i]):
            g -= pin.getFrameJacobian(m, data, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)[:3].T @ lam[i]
    return g


def pd_response(robot: RobotDescription, q, lam, stance, frame: str, direction, kp) -> PdResponse:
    """The linear quasi-static response of the PD-held robot at configuration q (Pinocchio, 7 + nj) with contact
    forces lam (n_feet, 3) [N, world] on the `stance` feet to a unit force along `direction` (world) at `frame`.
    kp: (nj,) joint stiffness [N m/rad], in robot.joint_names order."""
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    q = np.asarray(q, dtype=float)
    lam = np.asarray(lam, dtype=float).reshape(-1, 3)
    stance = np.asarray(stance, dtype=bool).reshape(-1)
    u = np.asarray(direction, dtype=float)
    u = u / np.linalg.norm(u)
    nv, nb = m.nv, robot.n_base
    H = np.empty((nv, nv))
    for i in range(nv):
        e = np.zeros(nv)
        e[i] = FD_STEP
        H[:, i] = (_static_residual(robot, d, pin.integrate(m, q, e), lam)
                   - _static_residual(robot, d, pin.integrate(m, q, -e), lam)) / (2 * FD_STEP)
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    feet = [i for i in range(len(robot.foot_frames)) if stance[i]]
    Js = np.vstack([pin.getFrameJacobian(m, d, robot.frame_id(robot.foot_frames[i]), pin.LOCAL_WORLD_ALIGNED)[:3]
                    for i in feet]) if feet else np.zeros((0, nv))
    Je = pin.getFrameJacobian(m, d, robot.frame_id(frame), pin.LOCAL_WORLD_ALIGNED)[:3]
    K = H.copy()
    K[nb:, nb:] += np.diag(np.asarray(kp, dtype=float))
    nc = Js.shape[0]
    A = np.block([[K, -Js.T], [Js, np.zeros((nc, nc))]])
    sol = np.linalg.solve(A, np.concatenate([Je.T @ u, np.zeros(nc)]))
    dlam = np.zeros_like(lam)
    dlam[feet] = sol[nv:].reshape(-1, 3)
    return PdResponse(u, sol[:nv], dlam, -np.asarray(kp, dtype=float) * sol[nb:nv], Je @ sol[:nv])


def _first_crossing(c0: float, c1: float, c2: float) -> float:
    """Smallest s > 0 where c0 + c1 s + c2 s² changes from <= 0 to > 0 (inf if never)."""
    if abs(c2) < 1e-14:
        return -c0 / c1 if c1 > 1e-14 else np.inf
    roots = np.roots([c2, c1, c0])
    pos = [r.real for r in roots if abs(r.imag) < 1e-9 and r.real > 0]
    for s in sorted(pos):
        if c1 + 2 * c2 * s > 0:           # crossing upwards
            return s
    return np.inf


def pd_capacity(robot: RobotDescription, q, tau, lam, stance, normals, mu, frame: str, direction, kp,
                tau_max=None) -> tuple[float, str]:
    """(largest force [N] along `direction` (world) at `frame` the PD-held robot resists, what binds first:
    '<LEG> slips', '<LEG> lifts' or '<joint> saturates'). tau (nj,) [N m] and lam (n_feet, 3) [N, world]: the
    mesh point's torques and forces; normals (n_feet, 3) and mu (n_feet,) or a scalar: the contacts; tau_max
    default robot.tau_max. 0 if the mesh point already violates a limit."""
    r = pd_response(robot, q, lam, stance, frame, direction, kp)
    lam = np.asarray(lam, dtype=float).reshape(-1, 3)
    tau = np.asarray(tau, dtype=float).reshape(-1)
    stance = np.asarray(stance, dtype=bool).reshape(-1)
    mus = np.broadcast_to(np.asarray(mu, dtype=float), stance.shape)
    tmax = np.asarray(robot.tau_max if tau_max is None else tau_max, dtype=float)
    best, why = np.inf, "nothing binds"
    for i in np.nonzero(stance)[0]:
        n = np.asarray(normals[i], dtype=float)
        n = n / np.linalg.norm(n)
        n0, n1 = lam[i] @ n, r.dlam[i] @ n
        t0, t1 = lam[i] - n0 * n, r.dlam[i] - n1 * n
        leg = robot.legs[i]
        # slip: |t0 + s t1|² − μ² (n0 + s n1)² crosses zero upwards
        c0, c1 = t0 @ t0 - mus[i] ** 2 * n0 ** 2, 2 * (t0 @ t1 - mus[i] ** 2 * n0 * n1)
        if c0 > 1e-9 or n0 < 0:
            return 0.0, f"{leg} outside its friction cone already"
        s = _first_crossing(c0, c1, t1 @ t1 - mus[i] ** 2 * n1 ** 2)
        if s < best:
            best, why = s, f"{leg} slips"
        if n1 < 0 and -n0 / n1 < best:
            best, why = -n0 / n1, f"{leg} lifts"
    for j in range(tau.size):
        room = (tmax[j] - tau[j]) if r.dtau[j] > 0 else (-tmax[j] - tau[j])
        if abs(r.dtau[j]) > 1e-14 and room / r.dtau[j] < best:
            best, why = max(0.0, room / r.dtau[j]), f"{robot.joint_names[j]} saturates"
    return float(best), why
