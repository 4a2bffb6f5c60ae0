"""Modified Rodrigues parameters (MRP) for the base orientation, and the planner's configuration x_q.

Conventions
-----------
- σ (3) parametrises the base rotation R (body -> world): σ = e tan(θ/4) for a rotation by θ about the
  unit axis e. In quaternion terms σ = q_vec / (1 + q_w).
- R(σ) = I + (8 S² + 4 (1 − σᵀσ) S) / (1 + σᵀσ)²,  S = [σ]×.
- The MRP is singular only at θ = ±360° (|σ| → ∞). Every rotation has two MRPs, σ and its *shadow*
  σˢ = −σ / |σ|², with |σ| ≤ 1 ≤ |σˢ| (both have norm 1 at θ = 180°). Numerical routines return the
  canonical |σ| ≤ 1 representative; `mrp_canonical` switches to the shadow when |σ| > 1. Inside a
  trajectory optimisation σ is left alone (no switch): a plan that turns the base by less than ~±300°
  from σ = 0 never approaches the singularity.
- Planner configuration x_q (24) = [r (3, world, m), σ (3), 18 joint angles (rad), Pinocchio order].
  Velocity v (24) is Pinocchio's free-flyer convention: base linear velocity (m/s) and angular velocity
  (rad/s), both in the BODY frame, then joint rates (rad/s). (The paper, eq. 1, writes the base linear
  velocity in the inertial frame; roloma keeps Pinocchio's body-frame convention, hence R(σ) in
  `integrate_xq`.)
- Pinocchio q (25) = [r, quaternion (x, y, z, w), joints].

Functions marked "numpy or casadi" accept numpy arrays (shape (3,) / (24,)) or casadi SX/MX/DM column
vectors and return the same kind. The others are numpy only.
"""
from __future__ import annotations

import numpy as np

try:  # casadi is a hard dependency of the planner, but keep numpy-only use possible
    import casadi as ca
    _CA_TYPES: tuple = (ca.SX, ca.MX, ca.DM)
except ImportError:  # pragma: no cover
    ca = None
    _CA_TYPES = ()

__all__ = [
    "skew", "mrp_to_rot", "rot_to_mrp", "quat_to_mrp", "mrp_to_quat", "mrp_shadow", "mrp_canonical",
    "mrp_rate", "mrp_rate_matrix", "pin_q_to_xq", "xq_to_pin_q", "integrate_xq", "integrate_xq_exact",
    "so3_exp",
]


def _is_casadi(x) -> bool:
    return bool(_CA_TYPES) and isinstance(x, _CA_TYPES)


def skew(w):
    """[w]×, the 3x3 cross-product matrix (numpy or casadi)."""
    if _is_casadi(w):
        z = 0 * w[0]
        return ca.vertcat(ca.horzcat(z, -w[2], w[1]),
                          ca.horzcat(w[2], z, -w[0]),
                          ca.horzcat(-w[1], w[0], z))
    w = np.asarray(w, dtype=float).reshape(3)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _dot(a, b):
    return ca.dot(a, b) if _is_casadi(a) or _is_casadi(b) else float(np.dot(a, b))


def _mm(a, b):
    return ca.mtimes(a, b) if _is_casadi(a) or _is_casadi(b) else a @ b


def mrp_to_rot(sigma):
    """Rotation matrix R (body -> world) of the MRP σ (numpy or casadi); exact for any σ, incl. shadows."""
    if not _is_casadi(sigma):
        sigma = np.asarray(sigma, dtype=float).reshape(3)
    s2 = _dot(sigma, sigma)
    S = skew(sigma)
    eye = np.eye(3) if not _is_casadi(sigma) else type(sigma).eye(3)
    S2 = _mm(sigma.reshape((3, 1)), sigma.reshape((1, 3))) - s2 * eye      # S² = σσᵀ − σᵀσ I
    return eye + (8.0 * S2 + 4.0 * (1.0 - s2) * S) / (1.0 + s2) ** 2


def mrp_rate_matrix(sigma):
    """B(σ) with σ̇ = B(σ) ω_body: B = ¼[(1 − σᵀσ) I + 2 S + 2 σσᵀ] (numpy or casadi)."""
    if not _is_casadi(sigma):
        sigma = np.asarray(sigma, dtype=float).reshape(3)
        return 0.25 * ((1.0 - sigma @ sigma) * np.eye(3) + 2.0 * skew(sigma) + 2.0 * np.outer(sigma, sigma))
    s2 = ca.dot(sigma, sigma)
    return 0.25 * ((1.0 - s2) * ca.DM.eye(3) + 2.0 * skew(sigma) + 2.0 * ca.mtimes(sigma, sigma.T))


def mrp_rate(sigma, omega_body):
    """σ̇ [1/s] for the body-frame angular velocity ω_body [rad/s] (numpy or casadi).

    Written out without forming B(σ) to keep symbolic graphs small:
    σ̇ = ¼[(1 − σᵀσ) ω + 2 σ × ω + 2 σ (σᵀω)].
    """
    if _is_casadi(sigma) or _is_casadi(omega_body):
        s2 = ca.dot(sigma, sigma)
        return 0.25 * ((1.0 - s2) * omega_body + 2.0 * ca.cross(sigma, omega_body)
                       + 2.0 * sigma * ca.dot(sigma, omega_body))
    s = np.asarray(sigma, dtype=float).reshape(3)
    w = np.asarray(omega_body, dtype=float).reshape(3)
    return 0.25 * ((1.0 - s @ s) * w + 2.0 * np.cross(s, w) + 2.0 * s * (s @ w))


def mrp_shadow(sigma):
    """The shadow MRP −σ/|σ|² (same rotation); σ must be non-zero (numpy or casadi)."""
    if _is_casadi(sigma):
        return -sigma / ca.dot(sigma, sigma)
    s = np.asarray(sigma, dtype=float).reshape(3)
    n2 = s @ s
    if n2 == 0.0:
        raise ValueError("the zero MRP has no shadow (it is the shadow of the 360° rotation)")
    return -s / n2


def mrp_canonical(sigma):
    """σ if |σ| ≤ 1 else its shadow, i.e. the representative with rotation angle in [−180°, 180°].

    numpy; for casadi it returns a non-smooth if_else expression (do not use inside an NLP).
    """
    if _is_casadi(sigma):
        n2 = ca.dot(sigma, sigma)
        return ca.if_else(n2 > 1.0, -sigma / n2, sigma)
    s = np.asarray(sigma, dtype=float).reshape(3)
    n2 = s @ s
    return -s / n2 if n2 > 1.0 else s.copy()


def quat_to_mrp(q_xyzw) -> np.ndarray:
    """MRP (|σ| ≤ 1) of the unit quaternion (x, y, z, w) (normalised here; numpy)."""
    q = np.asarray(q_xyzw, dtype=float).reshape(4)
    n = np.linalg.norm(q)
    if not n > 0.0:
        raise ValueError("zero quaternion")
    q = q / n
    if q[3] < 0.0:
        q = -q
    return q[:3] / (1.0 + q[3])


def mrp_to_quat(sigma) -> np.ndarray:
    """Unit quaternion (x, y, z, w) of the MRP σ (numpy); w ≥ 0 iff |σ| ≤ 1."""
    s = np.asarray(sigma, dtype=float).reshape(3)
    s2 = s @ s
    return np.concatenate([2.0 * s / (1.0 + s2), [(1.0 - s2) / (1.0 + s2)]])


def _rot_to_quat(R: np.ndarray) -> np.ndarray:
    """Quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method, robust at 180°)."""
    R = np.asarray(R, dtype=float).reshape(3, 3)
    tr = np.trace(R)
    d = np.array([R[0, 0], R[1, 1], R[2, 2], tr])
    k = int(np.argmax(d))
    if k == 3:
        w = 0.5 * np.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        q = np.array([(R[2, 1] - R[1, 2]) * f, (R[0, 2] - R[2, 0]) * f, (R[1, 0] - R[0, 1]) * f, w])
    else:
        i, j, l = k, (k + 1) % 3, (k + 2) % 3
        qi = 0.5 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[l, l], 0.0))
        f = 0.25 / qi
        q = np.empty(4)
        q[i] = qi
        q[j] = (R[j, i] + R[i, j]) * f
        q[l] = (R[l, i] + R[i, l]) * f
        q[3] = (R[l, j] - R[j, l]) * f
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def rot_to_mrp(R) -> np.ndarray:
    """Canonical MRP (|σ| ≤ 1) of a rotation matrix (numpy). Robust for angles up to and at 180°."""
    return quat_to_mrp(_rot_to_quat(R))


def pin_q_to_xq(q) -> np.ndarray:
    """Pinocchio q (25: r, quat xyzw, joints) -> planner x_q (24: r, σ with |σ| ≤ 1, joints)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[:3], quat_to_mrp(q[3:7]), q[7:]])


def xq_to_pin_q(x_q) -> np.ndarray:
    """Planner x_q (24: r, σ, joints) -> Pinocchio q (25: r, unit quat xyzw, joints)."""
    x = np.asarray(x_q, dtype=float)
    return np.concatenate([x[:3], mrp_to_quat(x[3:6]), x[6:]])


def integrate_xq(x_q, v, h):
    """x_q ⊕ h v, first order (numpy or casadi; smooth, usable in an NLP).

    r' = r + h R(σ) v_lin (v_lin in BODY frame), σ' = σ + h σ̇(σ, ω_body), joints' = joints + h q̇.
    With v = v_{k+1} this is the semi-implicit Euler step q_{k+1} = q_k ⊕ h v_{k+1} of the paper
    (eqs. 12–13). h in s. σ is not canonicalised.
    """
    if _is_casadi(x_q) or _is_casadi(v) or _is_casadi(h):
        r, s, qj = x_q[0:3], x_q[3:6], x_q[6:]
        vl, w, qd = v[0:3], v[3:6], v[6:]
        return ca.vertcat(r + h * ca.mtimes(mrp_to_rot(s), vl), s + h * mrp_rate(s, w), qj + h * qd)
    x = np.asarray(x_q, dtype=float)
    v = np.asarray(v, dtype=float)
    s = x[3:6]
    return np.concatenate([x[:3] + h * mrp_to_rot(s) @ v[:3], s + h * mrp_rate(s, v[3:6]), x[6:] + h * v[6:]])


def so3_exp(w) -> np.ndarray:
    """exp([w]×) for a rotation vector w [rad] (numpy)."""
    w = np.asarray(w, dtype=float).reshape(3)
    th = np.linalg.norm(w)
    K = skew(w)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(th) / th * K + (1.0 - np.cos(th)) / th**2 * K @ K


def _se3_left_jacobian(w) -> np.ndarray:
    """V(w) with exp6((v, w)).translation = V(w) v."""
    w = np.asarray(w, dtype=float).reshape(3)
    th = np.linalg.norm(w)
    K = skew(w)
    if th < 1e-5:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return np.eye(3) + (1.0 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K


def integrate_xq_exact(x_q, v, h) -> np.ndarray:
    """Reference x_q ⊕ h v for a constant body twist over h (numpy), equal to `pin.integrate`.

    Base: M' = M exp6(h [v_lin, ω]) (rotation composed exactly: R' = R exp(h ω)); joints Euler.
    Returns the canonical |σ| ≤ 1 MRP.
    """
    x = np.asarray(x_q, dtype=float)
    v = np.asarray(v, dtype=float)
    R = mrp_to_rot(x[3:6])
    w = h * v[3:6]
    r_next = x[:3] + R @ (_se3_left_jacobian(w) @ (h * v[:3]))
    R_next = R @ so3_exp(w)
    return np.concatenate([r_next, rot_to_mrp(R_next), x[6:] + h * v[6:]])
