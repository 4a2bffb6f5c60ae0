"""Independent checks of a trajectory with Pinocchio's numerics (no CasADi): equations of motion,
contacts, friction, limits and task targets. Used by tests, `roloma plan` and the benchmarks.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from roloma_planner.model.contacts import friction_pyramid
from roloma_planner.model.robot import RobotDescription
from roloma_planner.trajectory import Trajectory


def eom_residuals(robot: RobotDescription, traj: Trajectory) -> np.ndarray:
    """(N, nv) residual of eq. 2 on every interval k with v̇_k = (v_{k+1} − v_k)/h:
    rnea(q_k, v_k, v̇_k, f_ext(λ_k)) − [0₆; τ_k], feet forces applied at the foot frames (world), and the
    plan's known load at the end-effector (meta['ee_load_n'], world) where it has one."""
    traj.check_robot(robot)
    m = robot.model
    d = m.createData()
    fids = [robot.frame_id(f) for f in robot.foot_frames]
    load = traj.meta.get("ee_load_n")
    if load is not None:
        fids.append(robot.frame_id(traj.meta.get("ee_frame") or robot.ee_frame))
    out = np.zeros((traj.n_intervals, m.nv))
    vdot = traj.vdot
    for k in range(traj.n_intervals):
        q = traj.q[k]
        pin.framesForwardKinematics(m, d, q)
        fext = pin.StdVec_Force()
        for _ in range(m.njoints):
            fext.append(pin.Force.Zero())
        for f, fid in enumerate(fids):
            lam = traj.lam[k, f] if f < traj.n_feet else np.asarray(load[k], dtype=float)
            if not np.any(lam):
                continue
            fr = m.frames[fid]
            oMi = d.oMi[fr.parentJoint]
            p_local = (fr.placement.translation)
            f_local = oMi.rotation.T @ lam
            fext[fr.parentJoint] += pin.Force(f_local, np.cross(p_local, f_local))
        tau = pin.rnea(m, d, q, traj.v[k], vdot[k], fext)
        out[k] = tau - np.concatenate([np.zeros(6), traj.tau[k]])
    return out


def frame_positions(robot: RobotDescription, traj: Trajectory, frame: str) -> np.ndarray:
    """(M, 3) world positions of `frame` at every mesh point."""
    m = robot.model
    d = m.createData()
    fid = robot.frame_id(frame)
    P = np.zeros((traj.q.shape[0], 3))
    for k, q in enumerate(traj.q):
        pin.framesForwardKinematics(m, d, q)
        P[k] = d.oMf[fid].translation
    return P


def check_trajectory(robot: RobotDescription, traj: Trajectory) -> dict:
    """Summary of the independent checks (all values are worst cases over the trajectory).

    eom_rel        max |EoM residual| / (m g)          (dimensionless; forces and torques alike)
    eom_abs        max |EoM residual|                  [N, N m]
    integ_err      max |q_{k+1} − q_k ⊕ h v_{k+1}| (Pinocchio integrate vs the planner's MRP Euler
                   step: the two differ at O(h² |ω|²); reported, not a pass/fail criterion)
    stance_drift   max displacement of a stance foot from its foothold   [m]
    swing_force    max |λ| of a swing foot                             [N]
    swing_min_height / swing_max_height   foot heights inside swing phases [m] (None: no swing)
    friction_viol  max violation of a friction-pyramid row              [N]
    tau_viol       max |τ| − τ_max (<= 0 when within limits)            [N m]
    v_viol         max |q̇_j| − v_max                                    [rad/s]
    ee_pos_err     max distance of the EE from its position targets     [m]
    ee_angle_err   max angle of the EE axis beyond its tolerance        [rad]
    """
    res = eom_residuals(robot, traj)
    out = {"eom_abs": float(np.abs(res).max()), "eom_rel": float(np.abs(res).max() / robot.weight)}
    out.update(_contact_checks(robot, traj))
    out["tau_viol"] = float((np.abs(traj.tau) - robot.tau_max).max())
    out["v_viol"] = float((np.abs(traj.v[:, robot.n_base:]) - robot.v_max).max())
    out["ee_pos_err"], out["ee_angle_err"] = _ee_target_errors(robot, traj)
    out["integ_err"] = _integration_error(robot, traj)
    return out


def _contact_checks(robot: RobotDescription, traj: Trajectory) -> dict:
    """stance_drift, friction_viol, swing_force, swing_min_height, swing_max_height (see
    `check_trajectory`) from the stance phases in the trajectory's meta data."""
    feet = np.stack([frame_positions(robot, traj, f) for f in robot.foot_frames], axis=1)   # (M, n_feet, 3)
    drift, fric = 0.0, 0.0
    for ph in traj.meta.get("stance_phases", []):
        f, s, e = ph["foot"], ph["start"], ph["end"]
        P = feet[s:e + 1, f]
        drift = max(drift, float(np.linalg.norm(P - np.asarray(ph["foothold"]), axis=1).max()))
        A = friction_pyramid(np.asarray(ph["normal"]), ph["mu"])
        fric = max(fric, float((traj.lam[s:e, f] @ A.T).max()))
    out = {"stance_drift": drift, "friction_viol": fric}
    swing = ~traj.stance
    out["swing_force"] = float(np.linalg.norm(traj.lam[swing], axis=-1).max()) if swing.any() else 0.0
    # knots strictly inside a swing (both adjacent intervals in swing): foot heights [m]
    inside = np.zeros(feet.shape[:2], dtype=bool)
    inside[1:-1] = swing[1:] & swing[:-1]
    out["swing_min_height"] = float(feet[inside][:, 2].min()) if inside.any() else None
    out["swing_max_height"] = float(feet[inside][:, 2].max()) if inside.any() else None
    return out


def _ee_target_errors(robot: RobotDescription, traj: Trajectory) -> tuple[float, float]:
    """(ee_pos_err [m], ee_angle_err [rad]) over the end-effector targets in the meta data."""
    ee = traj.meta.get("ee_frame", robot.ee_frame)
    m, d = robot.model, robot.model.createData()
    fid = robot.frame_id(ee)
    pos_err, ang_err = 0.0, 0.0
    for t in traj.meta.get("ee_targets", []):
        pin.framesForwardKinematics(m, d, traj.q[t["knot"]])
        M = d.oMf[fid]
        if t["position"] is not None:
            e = np.abs(M.translation - np.asarray(t["position"])) - t["pos_tol"]
            pos_err = max(pos_err, float(np.linalg.norm(np.maximum(e, 0.0))))
        if t["axis"] is not None:
            a = M.rotation @ np.asarray(t["axis"])
            cosang = float(np.clip(a @ np.asarray(t["direction"]) / np.linalg.norm(t["direction"]), -1, 1))
            if t.get("mode", "align") == "perpendicular":
                ang_err = max(ang_err, abs(np.arcsin(cosang)) - t["angle_tol"])
            else:
                ang_err = max(ang_err, np.arccos(cosang) - t["angle_tol"])
    return pos_err, float(ang_err)


def _integration_error(robot: RobotDescription, traj: Trajectory) -> float:
    """integ_err: max |q_{k+1} ⊖ (q_k ⊕ h v_{k+1})| with Pinocchio's integrate / difference."""
    m = robot.model
    integ = 0.0
    h = traj.h
    for k in range(traj.n_intervals):
        qn = pin.integrate(m, traj.q[k], h * traj.v[k + 1])
        integ = max(integ, float(np.abs(pin.difference(m, qn, traj.q[k + 1])).max()))
    return integ
