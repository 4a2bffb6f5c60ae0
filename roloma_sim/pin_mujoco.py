"""State conversions between Pinocchio (roloma's convention) and MuJoCo for a free-floating robot.

Pinocchio (see roloma_planner.model.robot):
  q = [p (3, world, m), quat (x, y, z, w) body->world, joints (n, rad)]
  v = [v_lin (3, base frame, m/s), omega (3, base frame, rad/s), joint rates (n)]
  a = dv/dt of the same components (spatial acceleration of the base, base frame)
MuJoCo free joint:
  qpos = [p (3, world), quat (w, x, y, z), joints]
  qvel = [v_lin (3, WORLD frame), omega (3, base frame), joint rates]
  qacc = d(qvel)/dt

With R the base rotation (body->world): qvel = T v, T = blockdiag(R, I3, I_n), and
qacc = T a + d with d = [R (omega x v_lin); 0; 0] (derivative of R v_lin).
Generalised forces map with the transpose (power is invariant): tau_pin = T^T tau_mj.
Hence the equations of motion M_mj qacc + c_mj = tau_mj become
  M_pin = T^T M_mj T,   nle_pin = T^T (c_mj + M_mj d).
Rotation helpers: `quat_wxyz_from_matrix`, `quat_xyzw_from_matrix` (the one home of these conversions).
All state functions take and return numpy arrays of the robot only (nq = 7 + n, nv = 6 + n); they do not need
the models. Arrays with a leading batch dimension are not supported (loop instead).
"""
from __future__ import annotations

import mujoco
import numpy as np


def quat_wxyz_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z), MuJoCo's order, of a 3x3 rotation matrix (mju_mat2Quat)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def quat_xyzw_from_matrix(R: np.ndarray) -> np.ndarray:
    """Unit quaternion (x, y, z, w), Pinocchio's and ROS's order, of a 3x3 rotation matrix."""
    return quat_wxyz_to_xyzw(quat_wxyz_from_matrix(R))


def quat_xyzw_to_wxyz(quat: np.ndarray) -> np.ndarray:
    """(x, y, z, w) -> (w, x, y, z)."""
    quat = np.asarray(quat, dtype=float)
    return np.array([quat[3], quat[0], quat[1], quat[2]])


def quat_wxyz_to_xyzw(quat: np.ndarray) -> np.ndarray:
    """(w, x, y, z) -> (x, y, z, w)."""
    quat = np.asarray(quat, dtype=float)
    return np.array([quat[1], quat[2], quat[3], quat[0]])


def rotation_from_quat_xyzw(quat: np.ndarray) -> np.ndarray:
    """3x3 rotation matrix (body->world) of a unit quaternion (x, y, z, w); normalises the input."""
    x, y, z, w = np.asarray(quat, dtype=float) / np.linalg.norm(quat)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def base_rotation(q: np.ndarray) -> np.ndarray:
    """Base rotation body->world of a Pinocchio configuration q."""
    return rotation_from_quat_xyzw(np.asarray(q)[3:7])


def _check(arr: np.ndarray, n_min: int, what: str) -> np.ndarray:
    arr = np.asarray(arr, dtype=float)
    if arr.ndim != 1 or arr.size < n_min:
        raise ValueError(f"{what}: expected a 1-D array with at least {n_min} entries, got shape {arr.shape}")
    return arr


# ---- configurations -------------------------------------------------------------------------------
def q_to_qpos(q: np.ndarray) -> np.ndarray:
    """Pinocchio q (xyz, quat xyzw, joints) -> MuJoCo qpos (xyz, quat wxyz, joints)."""
    q = _check(q, 7, "q")
    qpos = q.copy()
    qpos[3:7] = quat_xyzw_to_wxyz(q[3:7])
    return qpos


def qpos_to_q(qpos: np.ndarray) -> np.ndarray:
    """MuJoCo qpos (xyz, quat wxyz, joints) -> Pinocchio q (xyz, quat xyzw, joints)."""
    qpos = _check(qpos, 7, "qpos")
    q = qpos.copy()
    q[3:7] = quat_wxyz_to_xyzw(qpos[3:7])
    return q


# ---- velocities -----------------------------------------------------------------------------------------
def velocity_map(q: np.ndarray) -> np.ndarray:
    """T (nv x nv) with qvel = T v at configuration q (Pinocchio q): blockdiag(R, I3, I)."""
    q = _check(q, 7, "q")
    T = np.eye(q.size - 1)
    T[:3, :3] = base_rotation(q)
    return T


def v_to_qvel(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Pinocchio v (base lin & ang in the base frame) -> MuJoCo qvel (lin in world, ang in base frame)."""
    q, v = _check(q, 7, "q"), _check(v, 6, "v")
    qvel = v.copy()
    qvel[:3] = base_rotation(q) @ v[:3]
    return qvel


def qvel_to_v(q: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """MuJoCo qvel -> Pinocchio v at Pinocchio configuration q."""
    q, qvel = _check(q, 7, "q"), _check(qvel, 6, "qvel")
    v = qvel.copy()
    v[:3] = base_rotation(q).T @ qvel[:3]
    return v


# ---- accelerations ---------------------------------------------------------------------------------------
def qacc_offset(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d = [R (omega x v_lin); 0; 0] so that qacc = T a + d (Pinocchio q, v)."""
    q, v = _check(q, 7, "q"), _check(v, 6, "v")
    d = np.zeros(v.size)
    d[:3] = base_rotation(q) @ np.cross(v[3:6], v[:3])
    return d


def a_to_qacc(q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """Pinocchio a = dv/dt -> MuJoCo qacc (includes the R (omega x v) term)."""
    a = _check(a, 6, "a")
    qacc = a.copy()
    qacc[:3] = base_rotation(q) @ (a[:3] + np.cross(v[3:6], v[:3]))
    return qacc


def qacc_to_a(q: np.ndarray, v: np.ndarray, qacc: np.ndarray) -> np.ndarray:
    """MuJoCo qacc -> Pinocchio a = dv/dt (Pinocchio q and v)."""
    qacc, v = _check(qacc, 6, "qacc"), _check(v, 6, "v")
    a = qacc.copy()
    a[:3] = base_rotation(q).T @ qacc[:3] - np.cross(v[3:6], v[:3])
    return a


# ---- generalised forces and dynamics terms ----------------------------------------------------------------
def force_mj_to_pin(q: np.ndarray, f_mj: np.ndarray) -> np.ndarray:
    """MuJoCo generalised force (qfrc_*) -> Pinocchio generalised force: T^T f (base force in base frame)."""
    f = _check(f_mj, 6, "f_mj").copy()
    f[:3] = base_rotation(q).T @ f[:3]
    return f


def force_pin_to_mj(q: np.ndarray, f_pin: np.ndarray) -> np.ndarray:
    """Pinocchio generalised force -> MuJoCo qfrc (inverse of force_mj_to_pin)."""
    f = _check(f_pin, 6, "f_pin").copy()
    f[:3] = base_rotation(q) @ f[:3]
    return f


def mass_matrix_mj_to_pin(q: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
    """M_pin = T^T M_mj T (the dense MuJoCo mass matrix from mj_fullM)."""
    T = velocity_map(q)
    return T.T @ np.asarray(M_mj, dtype=float) @ T


def bias_mj_to_pin(q: np.ndarray, v: np.ndarray, qfrc_bias: np.ndarray, M_mj: np.ndarray) -> np.ndarray:
    """Pinocchio nle(q, v) = T^T (qfrc_bias + M_mj d) from MuJoCo's qfrc_bias and dense mass matrix."""
    return force_mj_to_pin(q, np.asarray(qfrc_bias, dtype=float) + np.asarray(M_mj) @ qacc_offset(q, v))
