"""Smallest unrejectable force (SUF) of a given trajectory: the paper's NLP Problem 2 (Sec. 3.4.2).

At mesh point k (configuration q_k, torques τ_k, world-frame foot forces λ_k, stance set S_k; the last
mesh point M-1 uses interval N-1's τ, λ and stance) a world force f = ρ u (‖u‖ ≤ 1) on the origin of the
disturbance frame (default the end effector, any frame of the model allowed) is rejected with v̇ unchanged
by the affine response Δλ = K̄_λ u, Δτ = K̄_τ u:

    Sᵀ K̄_τ + J_sᵀ K̄_λ + J_eᵀ ρ = 0                                   (eq. 17)
    base rows:   J_s^baseᵀ K̄_λ + J_e^baseᵀ ρ = 0                     (eq. 18, 6 x 3 equalities)
    limb rows:   K̄_τ = −(J_s^limbsᵀ K̄_λ + J_e^limbsᵀ ρ)              (18 x 3)
    friction:    a_iᵀ λ_f + ‖K̄_λ,fᵀ a_i‖ ≤ 0   (5 pyramid rows per stance foot, incl. −n)  (eq. 16)
    torques:     |τ_j| + ‖K̄_τ[j, :]‖ ≤ τ_max,j                         (eq. 19)
    maximise ρ ≥ 0                                                     (eq. 15, 20)

J_s: stacked linear LOCAL_WORLD_ALIGNED Jacobians (3 x nv) of the stance feet, J_e: the same for the
disturbance frame (Pinocchio numerics). K̄_λ rows of swing feet are not variables (zero).

Every mesh point is an independent second-order-cone programme (SOCP): 37 variables (ρ and K̄_λ for
four stance feet), 18 equalities, 4-dimensional cones for the friction rows and the leg torques, and
linear bounds ‖J_e[:, j]‖ ρ ≤ τ_max,j − |τ_j| for the joints no stance foot moves (the arm for an end
effector force: their Δτ depends on ρ alone). `suf_profile` solves them with Clarabel (interior point,
global optimum) in block-diagonal chunks of 8 mesh points that share one sparsity pattern, so one
solver set-up per pattern is re-used through `update` (measured fastest; `batch="block"` puts all
points in one problem, `batch="loop"` one problem per point). The normal-row cones are left out there
because the four faces imply them (see `_build_group`). `suf_profile_nlp` writes the paper's formulation
as ONE smooth NLP over all mesh points (CasADi + IPOPT; all five rows, the cones in squared form
‖w / s‖² ≤ 1 with the constant margin s > 0); both agree to ~1e-8 relative.
The independent brute-force check (one direction at a time, a linear programme) used by the tests and
benchmarks is `roloma_planner.nlp.oracles`.

Naming of the binding constraint: "friction <leg> face <i>" (i = 0..3: the ±t, ±b faces of
`contacts.friction_pyramid`), "friction <leg> normal" (the −n row: the foot would lift) and
"torque <joint>". Units: N, N m.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from roloma_planner.model.contacts import FACE_NAMES, PYRAMID_ROWS, friction_pyramid
from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.layout import Layout
from roloma_planner.trajectory import Trajectory
from roloma_planner.requests import SufProfile, SufStats

VIOLATION_TOL = 1e-6         # [N], [N m]: a current margin below -tol is a violated constraint


# ---- results -------------------------------------------------------------------------------------
@dataclass
class SufResult(SufStats):
    """SUF per mesh point of a trajectory and the optimal gains.

    Arrays over the M mesh points. Friction arrays are (M, 4, 5) per foot and pyramid row (NaN where
    the foot is not a stance foot with adaptable force), torque arrays (M, 18).
    margin = the current constraint margin (−aᵀλ, τ_max − |τ|); slack = margin − ‖K̄ᵀa‖ at the optimum.
    share = the fraction of ρ_k that the constraint's dual accounts for (ρ_k = Σ dual·margin, so the
    shares of a mesh point add up to 1; 0 for inactive constraints).
    """

    t: np.ndarray                       # (M,) [s]
    suf: np.ndarray                     # (M,) [N]
    frame: str
    K_lambda: np.ndarray                # (M, 4, 3, 3): Δλ_f = K_lambda[k, f] @ u
    K_tau: np.ndarray                   # (M, 18, 3): Δτ = K_tau[k] @ u
    binding: list[str]
    status: list[str]                   # per point: "optimal", "violated", "faulted frame", solver status
    friction_margin: np.ndarray
    friction_slack: np.ndarray
    friction_share: np.ndarray
    torque_margin: np.ndarray
    torque_slack: np.ndarray
    torque_share: np.ndarray
    solve_s: float                      # wall time of the whole computation (Jacobians + build + solve)
    solver: str = "clarabel"
    timings: dict = field(default_factory=dict)    # jacobians_s, build_s, solve_s (solver only)
    stats: dict = field(default_factory=dict)      # n_vars, n_constraints, nnz, iterations, ...
    exclude_legs: tuple[str, ...] = ()

    @property
    def violated(self) -> np.ndarray:
        """(M,) bool: the trajectory itself violates a friction or torque constraint there."""
        return np.array([s == "violated" for s in self.status])

    def to_profile(self, trajectory_id: str = "") -> SufProfile:
        return SufProfile(self.t, self.suf, self.frame, list(self.binding), trajectory_id)


@dataclass
class LegFaultResult:
    """SUF of the full robot and with each leg unable to adapt (Fig. 5 of the paper)."""

    full: SufResult
    legs: dict[str, SufResult]
    weakest_leg: str                    # lowest mean SUF (ties: lowest minimum)

    def summary(self) -> dict[str, dict[str, float]]:
        return {leg: {"mean": r.suf_mean, "min": r.suf_min} for leg, r in self.legs.items()}


# ---- per mesh point inputs -------------------------------------------------------------------------
@dataclass
class SufInputs:
    """Per mesh point data of the SUF (sizes for this robot: nq 25, nv 24, n_tau 18, 4 feet)."""

    t: np.ndarray            # (M,)
    q: np.ndarray            # (M, nq)
    tau: np.ndarray          # (M, n_tau)
    lam: np.ndarray          # (M, n_feet, 3)
    stance: np.ndarray       # (M, n_feet) bool
    A: np.ndarray            # (M, n_feet, 5, 3) friction pyramid rows
    Js: np.ndarray           # (M, n_feet, 3, nv) feet, columns [base | joints in robot.joint_names order]
    Je: np.ndarray           # (M, 3, nv) disturbance frame
    tau_max: np.ndarray      # (n_tau,)
    layout: Layout
    jacobian_s: float = 0.0


def contact_params(robot: RobotDescription, traj: Trajectory, mu: float | None):
    """(N, n_feet, 3) normals and (N, n_feet) friction coefficients from the trajectory's stance phases
    (`mu` overrides every coefficient)."""
    N, nf = traj.stance.shape
    normals = np.tile([0.0, 0.0, 1.0], (N, nf, 1))
    mu_default = traj.meta.get("mu") if traj.meta.get("mu") is not None else robot.mu
    mus = np.full((N, nf), float(mu_default))
    for p in traj.meta.get("stance_phases", []) or []:
        f, a, b = int(p["foot"]), int(p["start"]), int(p["end"])
        if "normal" in p and p["normal"] is not None:
            n = np.asarray(p["normal"], dtype=float)
            normals[a:b, f] = n / np.linalg.norm(n)
        if p.get("mu") is not None:
            mus[a:b, f] = float(p["mu"])
    if mu is not None:
        mus[:] = float(mu)
    return normals, mus


def _joint_columns(robot: RobotDescription) -> np.ndarray:
    """Velocity indices [base 0..n_base-1, idx_v of robot.joint_names...] (nv,)."""
    m = robot.model
    idx = [m.joints[m.getJointId(n)].idx_v for n in robot.joint_names]
    return np.array(list(range(robot.n_base)) + idx)


def frame_jacobians(robot: RobotDescription, q: np.ndarray, frame: str):
    """Linear LOCAL_WORLD_ALIGNED Jacobians at each configuration of q (M, 25) (or one (25,)):
    feet (M, n_feet, 3, nv) and the frame (M, 3, nv), columns [base | joints in robot.joint_names order]."""
    import pinocchio as pin

    q = np.atleast_2d(np.asarray(q, dtype=float))
    model = robot.model
    data = model.createData()
    fid_e = robot.frame_id(frame)
    fid_s = [robot.frame_id(f) for f in robot.foot_frames]
    cols = _joint_columns(robot)
    M = q.shape[0]
    Js = np.empty((M, len(fid_s), 3, robot.nv))
    Je = np.empty((M, 3, robot.nv))
    for k in range(M):
        pin.computeJointJacobians(model, data, q[k])
        pin.updateFramePlacements(model, data)
        for i, fid in enumerate(fid_s):
            Js[k, i] = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
        Je[k] = pin.getFrameJacobian(model, data, fid_e, pin.LOCAL_WORLD_ALIGNED)[:3, cols]
    return Js, Je


def suf_inputs(robot: RobotDescription, traj: Trajectory, frame: str, mu=None, tau_max=None) -> SufInputs:
    """The per mesh point data of a SUF analysis: τ, λ, stance of the interval, friction pyramids, the feet's
    and the frame's Jacobians; checks the trajectory (sizes, finite values)."""
    t0 = time.perf_counter()
    M, N = traj.t.shape[0], traj.n_intervals
    if N < 1:
        raise ValueError("the trajectory needs at least 2 mesh points")
    traj.check_robot(robot)
    for name in ("q", "tau", "lam"):
        if not np.all(np.isfinite(getattr(traj, name))):
            raise ValueError(f"the trajectory's {name} contains NaN or inf")
    iv = np.minimum(np.arange(M), N - 1)               # mesh point -> interval of its τ, λ, stance
    normals, mus = contact_params(robot, traj, mu)
    nf = len(robot.legs)
    A = np.empty((M, nf, PYRAMID_ROWS, 3))
    cache: dict = {}
    for k in range(M):
        for f in range(nf):
            key = (tuple(normals[iv[k], f]), float(mus[iv[k], f]))
            if key not in cache:
                cache[key] = friction_pyramid(normals[iv[k], f], mus[iv[k], f])
            A[k, f] = cache[key]
    Js, Je = frame_jacobians(robot, traj.q, frame)
    tmax = np.asarray(robot.tau_max if tau_max is None else tau_max, dtype=float).reshape(-1)
    if tmax.shape != (robot.nj,):
        raise ValueError(f"tau_max needs {robot.nj} entries, got {tmax.shape}")
    return SufInputs(traj.t.copy(), traj.q, traj.tau[iv], traj.lam[iv], traj.stance[iv].copy(), A, Js, Je,
                   tmax, Layout.of(robot), time.perf_counter() - t0)


# ---- one SOCP per mesh point as dense blocks ---------------------------------------------------------
@dataclass
class _Group:
    """Mesh points sharing the same adaptable feet: dense SOCP data A (G, R, n), b (G, R).

    Rows per point: n_eq = 18 equalities (eq. 18); the nonnegative rows ρ ≥ 0 and ‖J_e[:, j]‖ ρ ≤ margin_j for
    the joints no adaptable foot moves (their Δτ = −J_e[:, j]ᵀ ρ u depends on ρ alone, so the cone
    is a linear bound); then 4-row SOCs (margin; w) for the `nface` pyramid rows of every adaptable foot
    (5, or the 4 faces when the normal row is implied, see `_build_group`) and for the other torques. Variables x = [ρ, vec(K̄_λ)] with K̄_λ (3 ns x 3) row-major, K[r, c] at
    1 + 3 r + c. Clarabel form A x + s = b, s in the cones.
    """

    points: np.ndarray       # (G,) mesh point indices
    feet: tuple[int, ...]    # adaptable feet (stance and not faulted)
    cone_joints: np.ndarray  # joints with a torque cone (moved by an adaptable foot)
    lin_joints: np.ndarray   # joints with a linear torque bound on ρ
    n_eq: int                # rows of eq. 18 (Layout.n_balance_rows)
    A: np.ndarray = None
    b: np.ndarray = None
    nface: int = PYRAMID_ROWS

    @property
    def nvar(self) -> int:
        return 1 + 9 * len(self.feet)

    @property
    def nlin(self) -> int:
        return 1 + len(self.lin_joints)

    @property
    def ncone(self) -> int:
        return self.nface * len(self.feet) + len(self.cone_joints)

    @property
    def nrows(self) -> int:
        return self.n_eq + self.nlin + 4 * self.ncone

    @property
    def fric_heads(self) -> np.ndarray:
        return self.n_eq + self.nlin + 4 * np.arange(self.nface * len(self.feet))

    @property
    def torque_heads(self) -> np.ndarray:
        return self.n_eq + self.nlin + 4 * self.nface * len(self.feet) + 4 * np.arange(len(self.cone_joints))

    @property
    def lin_rows(self) -> np.ndarray:
        return self.n_eq + 1 + np.arange(len(self.lin_joints))

    def subset(self, sl) -> "_Group":
        return _Group(self.points[sl], self.feet, self.cone_joints, self.lin_joints, self.n_eq, self.A[sl],
                      self.b[sl], self.nface)


def _build_group(inp: SufInputs, points: np.ndarray, feet: tuple[int, ...], joints: np.ndarray,
                 joint_foot: np.ndarray, drop_implied: bool = False) -> _Group:
    """Dense blocks of the mesh points `points` (see `_Group`). joint_foot[j]: the foot whose leg
    joint j belongs to (-1 for the arm); `joints`: the joints that get a torque constraint.

    drop_implied: leave out the normal-row cones. With c = μ/√2 > 0 they are implied by the faces:
    (t − c n) + (−t − c n) = −2 c n, so by the triangle inequality
    2c ‖K̄ᵀn‖ ≤ ‖K̄ᵀ(t − c n)‖ + ‖K̄ᵀ(−t − c n)‖ ≤ −(t − c n)ᵀλ − (−t − c n)ᵀλ = 2c nᵀλ.
    Same optimum, one cone in five fewer (used for μ > 0 only)."""
    G, ns = len(points), len(feet)
    fl = list(feet)
    in_feet = np.isin(joint_foot[joints], fl)
    nface = PYRAMID_ROWS
    if drop_implied and ns:
        Af = inp.A[points][:, fl]
        c_fric = 0.5 * np.linalg.norm(Af[:, :, 0] + Af[:, :, 1], axis=-1)   # μ/√2 of every foot
        if np.all(c_fric > 1e-9):
            nface = 4
    nb, nv = inp.layout.n_base, inp.layout.nv
    grp = _Group(points, feet, joints[in_feet], joints[~in_feet], inp.layout.n_balance_rows, nface=nface)
    cj, lj = grp.cone_joints, grp.lin_joints
    n, R = grp.nvar, grp.nrows
    A = np.zeros((G, R, n))
    b = np.zeros((G, R))
    Js = inp.Js[points][:, fl].reshape(G, 3 * ns, nv)           # (G, 3ns, nv)
    Je = inp.Je[points]                                          # (G, 3, nv)
    rK = np.arange(3 * ns)
    for c in range(3):
        # equalities: row 3 i + c, i = base dof
        rows = 3 * np.arange(nb) + c
        A[:, rows, 0] = Je[:, c, :nb]
        A[:, rows[:, None], 1 + 3 * rK[None, :] + c] = np.transpose(Js[:, :, :nb], (0, 2, 1))
    A[:, grp.n_eq, 0] = -1.0                                     # ρ ≥ 0
    tmarg = inp.tau_max[None, :] - np.abs(inp.tau[points])       # (G, n_tau)
    if len(lj):
        A[:, grp.lin_rows, 0] = np.linalg.norm(Je[:, :, nb + lj], axis=1)
        b[:, grp.lin_rows] = tmarg[:, lj]
    if ns:
        Af = inp.A[points][:, fl][:, :, :nface]                  # (G, ns, nface, 3)
        lam = inp.lam[points][:, fl]                             # (G, ns, 3)
        heads = grp.fric_heads                                   # cone (p, i): p-major
        b[:, heads] = -np.einsum("gpid,gpd->gpi", Af, lam).reshape(G, -1)
        p_idx = np.repeat(np.arange(ns), nface)
        i_idx = np.tile(np.arange(nface), ns)
        for c in range(3):
            for d in range(3):
                A[:, heads + 1 + c, 1 + 3 * (3 * p_idx + d) + c] = Af[:, p_idx, i_idx, d]
    if len(cj):
        heads = grp.torque_heads
        b[:, heads] = tmarg[:, cj]
        for c in range(3):
            A[:, heads + 1 + c, 0] = Je[:, c, nb + cj]
            cols = 1 + 3 * rK + c                                 # (3ns,)
            A[:, (heads + 1 + c)[:, None], cols[None, :]] = np.transpose(Js[:, :, nb + cj], (0, 2, 1))
    grp.A, grp.b = A, b
    return grp


def _cones(grp: _Group) -> list:
    import clarabel

    return ([clarabel.ZeroConeT(grp.n_eq), clarabel.NonnegativeConeT(grp.nlin)]
            + [clarabel.SecondOrderConeT(4)] * grp.ncone)


def _clarabel_settings(tol: float):
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    s.tol_gap_abs = tol
    s.tol_gap_rel = tol
    s.tol_feas = tol
    s.presolve_enable = False
    s.chordal_decomposition_enable = False
    s.iterative_refinement_enable = False      # measured: ~30 % faster, same optimum to ~1e-9

    return s


# ---- the SUF ----------------------------------------------------------------------------------------
def classify_mesh_points(robot: RobotDescription, inp: SufInputs, exclude_legs, violation_tol: float):
    """Classify the mesh points: violated (current state outside a constraint), faulted frame
    (the frame is moved by a faulted leg's joints), or solvable; group the solvable ones."""
    M, nf = inp.stance.shape
    legs = list(robot.legs)
    for leg in exclude_legs:
        if leg not in legs:
            raise ValueError(f"unknown leg '{leg}'; legs are {legs}")
    faulted_feet = np.array([leg in exclude_legs for leg in legs])
    faulted_joints = np.zeros(robot.nj, dtype=bool)
    for leg in exclude_legs:
        faulted_joints[robot.leg_joint_indices(leg)] = True
    fmargin = -np.einsum("kfid,kfd->kfi", inp.A, inp.lam)               # (M, 4, 5)
    fmargin = np.where(inp.stance[:, :, None], fmargin, np.nan)
    tmargin = inp.tau_max[None, :] - np.abs(inp.tau)                     # (M, n_tau)
    status = ["optimal"] * M
    binding = [""] * M
    joints = np.flatnonzero(~faulted_joints)
    fm = np.where(np.isnan(fmargin), np.inf, fmargin).reshape(M, -1)
    worst_f, worst_t = fm.argmin(axis=1), tmargin.argmin(axis=1)
    fmin, tmin = fm[np.arange(M), worst_f], tmargin[np.arange(M), worst_t]
    violated = np.minimum(fmin, tmin) < -violation_tol
    moved = faulted_joints[None, :] & (np.linalg.norm(inp.Je[:, :, inp.layout.n_base:], axis=1) > 1e-12)  # (M, n_tau)
    for k in np.flatnonzero(violated):
        status[k] = "violated"
        if fmin[k] <= tmin[k]:
            f, i = divmod(int(worst_f[k]), PYRAMID_ROWS)
            binding[k] = f"friction {legs[f]} {FACE_NAMES[i]} (violated)"
        else:
            binding[k] = f"torque {robot.joint_names[worst_t[k]]} (violated)"
    for k in np.flatnonzero(~violated & moved.any(axis=1)):
        status[k] = "faulted frame"
        binding[k] = f"torque {robot.joint_names[int(np.flatnonzero(moved[k])[0])]} (faulted)"
    groups: dict[tuple[int, ...], list[int]] = {}
    adapt = inp.stance & ~faulted_feet[None, :]
    for k in np.flatnonzero(~violated & ~moved.any(axis=1)):
        groups.setdefault(tuple(int(f) for f in np.flatnonzero(adapt[k])), []).append(int(k))
    return fmargin, tmargin, status, binding, groups, joints


def _extract(robot, inp, grp: _Group, x: np.ndarray, z: np.ndarray | None, out: dict) -> None:
    """Scatter the solution of a group (x (G, n), z (G, R) duals or None) into the result arrays."""
    G, ns = len(grp.points), len(grp.feet)
    pts, fl = grp.points, list(grp.feet)
    rho = np.maximum(x[:, 0], 0.0)
    K = x[:, 1:].reshape(G, ns, 3, 3)
    out["suf"][pts] = rho
    Kl = np.zeros((G, len(robot.legs), 3, 3))
    if ns:
        Kl[:, fl] = K
    out["K_lambda"][pts] = Kl
    Js, nb = inp.Js[pts], inp.layout.n_base                              # (G, n_feet, 3, nv)
    Ktau = -(np.einsum("gfdj,gfdc->gjc", Js[..., nb:], Kl)
             + np.transpose(inp.Je[pts][:, :, nb:], (0, 2, 1)) * rho[:, None, None])
    out["K_tau"][pts] = Ktau
    inv_rho = 1.0 / np.maximum(rho, 1e-300)
    if ns:
        Af = inp.A[pts][:, fl]
        w = np.einsum("gpid,gpdc->gpic", Af, K)                           # (G, ns, 5, 3)
        marg = np.maximum(out["friction_margin"][pts][:, fl], 0.0)        # (G, ns, 5), as solved
        sl = np.full((G, len(robot.legs), PYRAMID_ROWS), np.nan)
        sl[:, fl] = marg - np.linalg.norm(w, axis=-1)
        out["friction_slack"][pts] = sl
        if z is not None:
            nfc = grp.nface
            sh = np.zeros((G, len(robot.legs), PYRAMID_ROWS))
            sh[:, fl, :nfc] = (z[:, grp.fric_heads] * grp.b[:, grp.fric_heads]).reshape(G, ns, nfc)
            out["friction_share"][pts] = sh * inv_rho[:, None, None]
    jj = np.concatenate([grp.cone_joints, grp.lin_joints]).astype(int)
    tsl = np.full((G, robot.nj), np.nan)
    tsl[:, jj] = out["torque_margin"][pts][:, jj] - np.linalg.norm(Ktau[:, jj], axis=-1)
    out["torque_slack"][pts] = tsl
    if z is not None:
        rows = np.concatenate([grp.torque_heads, grp.lin_rows]).astype(int)
        tsh = np.zeros((G, robot.nj))
        tsh[:, jj] = z[:, rows] * grp.b[:, rows]
        out["torque_share"][pts] = tsh * inv_rho[:, None]


def _binding_names(robot, out: dict, status: list[str], binding: list[str], tie: float = 1e-5) -> None:
    """Binding constraint per solved point: the smallest relative slack (slack / margin); among
    constraints within `tie` of it, the one with the largest dual share."""
    legs, names = list(robot.legs), list(robot.joint_names)
    labels = [f"friction {leg} {face}" for leg in legs for face in FACE_NAMES] + [f"torque {j}" for j in names]
    M = len(status)
    fm, fs = out["friction_margin"].reshape(M, -1), out["friction_slack"].reshape(M, -1)
    tm, ts = out["torque_margin"], out["torque_slack"]
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.concatenate([np.where(np.isnan(fs), np.inf, fs / np.maximum(fm, 1e-12)),
                              np.where(np.isnan(ts), np.inf, ts / np.maximum(tm, 1e-12))], axis=1)
    share = np.nan_to_num(np.concatenate([out["friction_share"].reshape(M, -1), out["torque_share"]], axis=1))
    rmin = rel.min(axis=1)
    cand = rel <= rmin[:, None] + tie
    best = np.where(cand, share, -np.inf).argmax(axis=1)
    for k in range(M):
        if not binding[k]:
            binding[k] = labels[best[k]] if np.isfinite(rmin[k]) else "none"


def _empty_out(inp: SufInputs, nf: int, nj: int, fmargin, tmargin) -> dict:
    M = inp.t.shape[0]
    return {"suf": np.zeros(M), "K_lambda": np.zeros((M, nf, 3, 3)), "K_tau": np.zeros((M, nj, 3)),
            "friction_margin": fmargin, "friction_slack": np.full((M, nf, PYRAMID_ROWS), np.nan),
            "friction_share": np.zeros((M, nf, PYRAMID_ROWS)), "torque_margin": tmargin,
            "torque_slack": np.full((M, nj), np.nan), "torque_share": np.zeros((M, nj))}


def _block_sparse(groups: list[_Group]):
    """Stack the groups' dense blocks into one block-diagonal CSC matrix (+ b, cones, offsets)."""
    import scipy.sparse as sp

    rows, cols, vals, bs = [], [], [], []
    r_off = c_off = 0
    offsets = []
    for grp in groups:
        G, R, n = grp.A.shape
        g, r, c = np.nonzero(grp.A)
        rows.append(r_off + g * R + r)
        cols.append(c_off + g * n + c)
        vals.append(grp.A[g, r, c])
        bs.append(grp.b.ravel())
        offsets.append((r_off, c_off))
        r_off += G * R
        c_off += G * n
    A = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(r_off, c_off))
    return A, np.concatenate(bs), offsets, r_off, c_off


def _prepare(robot: RobotDescription, traj: Trajectory, frame, exclude_legs, mu, tau_max, violation_tol,
             drop_implied: bool = False):
    """Inputs, point classification and the dense blocks (margins in [-tol, 0) clamped to 0)."""
    frame = frame or robot.ee_frame
    robot.frame_id(frame)
    exclude_legs = tuple(exclude_legs)
    inp = suf_inputs(robot, traj, frame, mu, tau_max)
    t0 = time.perf_counter()
    fmargin, tmargin, status, binding, groups, joints = classify_mesh_points(robot, inp, exclude_legs, violation_tol)
    joint_foot = -np.ones(robot.nj, dtype=int)
    for f, leg in enumerate(robot.legs):
        joint_foot[robot.leg_joint_indices(leg)] = f
    grps = []
    for feet, pts in groups.items():
        g = _build_group(inp, np.array(pts), feet, joints, joint_foot, drop_implied)
        g.b = np.maximum(g.b, 0.0)
        grps.append(g)
    return frame, exclude_legs, inp, fmargin, tmargin, status, binding, grps, time.perf_counter() - t0


def _solve_chunk(grps: list[_Group], settings):
    """One block-diagonal Clarabel problem for the groups; returns x, z, offsets, stats."""
    import clarabel
    import scipy.sparse as sp

    A, b, offsets, R, n = _block_sparse(grps)
    cones = []
    c = np.zeros(n)
    for g, (ro, co) in zip(grps, offsets):
        cones += _cones(g) * len(g.points)
        c[co + g.nvar * np.arange(len(g.points))] = -1.0
    sol = clarabel.DefaultSolver(sp.csc_matrix((n, n)), c, A, b, cones, settings).solve()
    return np.asarray(sol.x), np.asarray(sol.z), offsets, str(sol.status), int(sol.iterations), (n, R, A.nnz)


def _solve_group_chunks(grp: _Group, size: int, settings):
    """Solve a group in block-diagonal chunks of `size` points, yielding (chunk, x, z, status, iters, sizes).

    All blocks of a group share one sparsity pattern (the union over its points, explicit zeros kept),
    so one Clarabel solver per chunk size is set up once and re-used with `update(A=, b=)`: the
    symbolic KKT factorisation and the cone set-up are not repeated (measured ~20 % faster)."""
    import clarabel
    import scipy.sparse as sp

    G, R, n = grp.A.shape
    cols, rows = np.nonzero(np.any(grp.A != 0.0, axis=0).T)      # column-major pattern of one block
    counts = np.bincount(cols, minlength=n)
    solvers: dict[int, object] = {}
    for a in range(0, G, size):
        ch = grp.subset(slice(a, a + size))
        m = len(ch.points)
        data = ch.A[:, rows, cols].ravel()
        b = ch.b.ravel()
        if m not in solvers:
            indices = (rows[None, :] + R * np.arange(m)[:, None]).ravel()
            indptr = np.concatenate([[0], np.cumsum(np.tile(counts, m))])
            A = sp.csc_matrix((data, indices, indptr), shape=(m * R, m * n))
            c = np.zeros(m * n)
            c[n * np.arange(m)] = -1.0
            solvers[m] = clarabel.DefaultSolver(sp.csc_matrix((m * n, m * n)), c, A, b, _cones(ch) * m, settings)
        else:
            solvers[m].update(A=data, b=b)
        sol = solvers[m].solve()
        yield ch, np.asarray(sol.x), np.asarray(sol.z), str(sol.status), int(sol.iterations), (m * n, m * R, data.size)


def _chunk_results(grps: list[_Group], batch: str, size: int, settings):
    """Solve the groups' SOCPs as `batch` says; yields (group, x, z, status, iterations, sizes) per group
    or chunk of a group (x, z of its points only; a one-problem "block" counts its sizes once)."""
    if batch == "block":
        if grps:
            x, z, offsets, st, it, sizes = _solve_chunk(grps, settings)
            for g, (ro, co) in zip(grps, offsets):
                G = len(g.points)
                yield g, x[co:co + G * g.nvar], z[ro:ro + G * g.nrows], st, it, sizes
                it, sizes = 0, (0, 0, 0)          # count the one problem once
        return
    for g in grps:    # a chunk never mixes groups: the blocks of a group share one layout
        yield from _solve_group_chunks(g, size, settings)


def _solve_clarabel(robot, inp: SufInputs, grps: list[_Group], batch: str, size: int, settings, out: dict,
                    status: list[str]) -> tuple[dict, float]:
    """Solve every group with Clarabel, scatter the solutions into `out` and mark the points where the
    solver failed in `status`. Returns (stats, solver-only wall time [s])."""
    iters, n_vars, n_cons, nnz, solve_only, n_problems = 0, 0, 0, 0, 0.0, 0
    t0 = time.perf_counter()
    for g, x, z, st, it, (n, R, nz) in _chunk_results(grps, batch, size, settings):
        solve_only += time.perf_counter() - t0
        G = len(g.points)
        iters += it
        n_vars, n_cons, nnz, n_problems = n_vars + n, n_cons + R, nnz + nz, n_problems + (1 if n else 0)
        _extract(robot, inp, g, x.reshape(G, g.nvar), z.reshape(G, g.nrows), out)
        if "Solved" not in st:
            for k in g.points:
                status[k] = f"solver: {st}"
        t0 = time.perf_counter()
    stats = {"n_vars": n_vars, "n_constraints": n_cons,
             "n_equalities": sum(g.n_eq * len(g.points) for g in grps),
             "n_cones": sum(g.ncone * len(g.points) for g in grps),
             "n_linear": sum(g.nlin * len(g.points) for g in grps),
             "nnz": nnz, "iterations": iters, "n_problems": n_problems,
             "iterations_per_problem": iters / max(1, n_problems), "batch": batch, "chunk": size,
             "n_points_solved": int(sum(len(g.points) for g in grps))}
    return stats, solve_only


def suf_profile(robot: RobotDescription, traj: Trajectory, frame: str | None = None,
                exclude_legs=(), solver: str = "clarabel", *, batch: str = "chunked", chunk: int = 8,
                drop_implied: bool = True,
                mu: float | None = None, tau_max=None, tol: float = 1e-8,
                violation_tol: float = VIOLATION_TOL) -> SufResult:
    """SUF ρ_k [N] at every mesh point of `traj` for a force on the origin of `frame` (default the
    end effector), as independent SOCPs solved to global optimality with Clarabel.

    exclude_legs: legs whose contact force and motors cannot adapt (K̄_λ rows and Δτ of the leg zero;
    if the frame itself is moved by such a leg's joints the SUF is 0, status "faulted frame").
    batch: how the independent SOCPs are handed to Clarabel: "chunked" (default: block-diagonal
    problems of `chunk` mesh points; measured fastest), "block" (all mesh points in one problem) or
    "loop" (one problem per mesh point). The optimum is the same.
    drop_implied: leave the normal-row cones out of the SOCPs (implied by the four faces for μ > 0, see
    `_build_group`; their slacks are still reported). Same optimum, fewer cones.
    mu, tau_max: override the trajectory's friction coefficients / the robot's torque limits.
    solver="ipopt" dispatches to `suf_profile_nlp`.
    A mesh point whose current λ or τ violates a constraint by more than `violation_tol` gets SUF 0
    and status "violated" (binding names the violated constraint); margins in [−tol, 0) count as 0.
    Raises ValueError for an unknown frame, leg, solver or batch mode.
    """
    if solver == "ipopt":
        return suf_profile_nlp(robot, traj, frame, exclude_legs, mu=mu, tau_max=tau_max,
                               violation_tol=violation_tol)
    if solver != "clarabel":
        raise ValueError(f"unknown solver '{solver}' (expected clarabel or ipopt)")
    if batch not in ("chunked", "block", "loop"):
        raise ValueError(f"unknown batch mode '{batch}' (expected chunked, block or loop)")
    t_start = time.perf_counter()
    frame, exclude_legs, inp, fmargin, tmargin, status, binding, grps, build_s = _prepare(
        robot, traj, frame, exclude_legs, mu, tau_max, violation_tol, drop_implied)
    out = _empty_out(inp, len(robot.legs), robot.nj, fmargin, tmargin)
    size = {"block": 1 << 30, "loop": 1, "chunked": max(1, int(chunk))}[batch]
    stats, solve_only = _solve_clarabel(robot, inp, grps, batch, size, _clarabel_settings(tol), out, status)
    _binding_names(robot, out, status, binding)
    timings = {"jacobians_s": inp.jacobian_s, "build_s": build_s, "solve_s": solve_only}
    return SufResult(t=inp.t, frame=frame, binding=binding, status=status, solve_s=time.perf_counter() - t_start,
                     solver="clarabel", timings=timings, stats=stats, exclude_legs=exclude_legs, **out)


# ---- the paper's formulation: one NLP (CasADi + IPOPT) -------------------------------------------------
def nlp2_problem(robot: RobotDescription, traj: Trajectory, frame: str | None = None, exclude_legs=(),
                 mu=None, tau_max=None, violation_tol: float = VIOLATION_TOL, rho_scale: float | None = None):
    """Build NLP Problem 2 over all mesh points. Returns a dict with the CasADi nlp ('x', 'f', 'g'),
    bounds, sizes and what `suf_profile_nlp` needs to unpack it.

    Variables per solved mesh point: ρ_k / rho_scale (≥ 0) and K̄_λk (9 per adaptable foot).
    Constraints per point: the 18 equalities of eq. 18 (linear here: the trajectory is constant), one
    smooth inequality per cone, ‖w‖² / s² − 1 ≤ 0 with w linear in the variables and the constant
    margin s > 0 (eq. 16, 19; a cone with s = 0 becomes the three equalities w = 0), and the linear
    torque bounds ‖J_e[:, j]‖ ρ ≤ s_j of the joints no adaptable foot moves (eq. 19 for those joints).
    """
    import scipy.sparse as sp

    t_start = time.perf_counter()
    frame, exclude_legs, inp, fmargin, tmargin, status, binding, grps, _ = _prepare(
        robot, traj, frame, exclude_legs, mu, tau_max, violation_tol)
    rho_scale = float(rho_scale or robot.weight / 4.0)
    A, b, offsets, R, n = _block_sparse(grps) if grps else (sp.csc_matrix((0, 0)), np.zeros(0), [], 0, 0)
    rho_mask, kind = _nlp2_row_kinds(grps, offsets, n, R)
    # variable scaling: x = D x̃ with ρ = rho_scale ρ̃
    dvec = np.ones(n)
    dvec[rho_mask] = rho_scale
    rows = _nlp2_rows((A @ sp.diags(dvec)).tocsr(), b, kind)
    pb = _nlp2_expressions(rows, b, rho_mask)
    pb.update({"groups": grps, "offsets": offsets, "dvec": dvec, "rho_scale": rho_scale, "inp": inp,
               "status": status, "binding": binding, "fmargin": fmargin, "tmargin": tmargin, "frame": frame,
               "exclude_legs": exclude_legs, "R": R, "heads_nl": rows["heads_nl"], "s_nl": rows["s_nl"],
               "lin_rows": rows["lin_rows"], "build_s": time.perf_counter() - t_start})
    return pb


def _nlp2_row_kinds(grps: list[_Group], offsets: list, n: int, R: int) -> tuple[np.ndarray, np.ndarray]:
    """(rho_mask (n,) bool: the ρ variables, kind (R,) int8 per row of the stacked conic blocks:
    0 equality, 1 ρ >= 0, 4 linear torque bound, 2 cone head (the margin), 3 cone body)."""
    rho_mask = np.zeros(n, dtype=bool)
    kind = np.empty(R, dtype=np.int8)
    for g, (ro, co) in zip(grps, offsets):
        rho_mask[co + g.nvar * np.arange(len(g.points))] = True
        per = np.full(g.nrows, 3, dtype=np.int8)
        per[:g.n_eq] = 0
        per[g.n_eq] = 1
        per[g.lin_rows] = 4
        per[np.concatenate([g.fric_heads, g.torque_heads]).astype(int)] = 2
        kind[ro:ro + len(g.points) * g.nrows] = np.tile(per, len(g.points))
    return rho_mask, kind


def _nlp2_rows(A, b: np.ndarray, kind: np.ndarray) -> dict:
    """The NLP's rows from the scaled conic rows A x + s = b: equalities Aeq (eq. 18, and the three
    body rows of a cone whose margin is 0), the linear torque bounds Alin (those that bind on ρ), and
    W = the cone bodies divided by their margin s > 0 (component 1, 2, 3 stacked), with the cone heads."""
    import scipy.sparse as sp

    heads = np.flatnonzero(kind == 2)
    s = b[heads]
    zero_cone = s <= 0.0
    eq_rows = np.sort(np.concatenate([np.flatnonzero(kind == 0)] + [heads[zero_cone] + d for d in (1, 2, 3)]))
    lin_rows = np.flatnonzero(kind == 4)
    lin_rows = lin_rows[np.abs(A[lin_rows]).sum(axis=1).A1 > 1e-12]   # 0 <= s: always satisfied
    heads_nl = heads[~zero_cone]
    s_nl = s[~zero_cone]
    W = sp.vstack([A[heads_nl + d].multiply(1.0 / s_nl[:, None]) for d in (1, 2, 3)]).tocsr()
    return {"Aeq": A[eq_rows], "Alin": A[lin_rows], "W": W, "lin_rows": lin_rows, "heads_nl": heads_nl,
            "s_nl": s_nl}


def _casadi_sparse(mat):
    """A scipy sparse matrix as a CasADi DM with the same sparsity."""
    import casadi as ca
    import scipy.sparse as sp

    mat = sp.csc_matrix(mat)
    mat.sort_indices()
    return ca.DM(ca.Sparsity(mat.shape[0], mat.shape[1], mat.indptr.tolist(), mat.indices.tolist()), mat.data)


def _nlp2_expressions(rows: dict, b: np.ndarray, rho_mask: np.ndarray) -> dict:
    """The CasADi nlp (x, f = −Σ ρ̃, g = [Aeq x; Alin x; ‖W x‖² − 1 per cone]), its bounds and sizes."""
    import casadi as ca

    Aeq, Alin, W, lin_rows = rows["Aeq"], rows["Alin"], rows["W"], rows["lin_rows"]
    n, nc = rho_mask.size, rows["heads_nl"].size
    x = ca.MX.sym("x", n)
    w = ca.mtimes(_casadi_sparse(W), x)
    w2 = w * w
    cone = w2[:nc] + w2[nc:2 * nc] + w2[2 * nc:] - 1.0
    g_expr = ca.densify(ca.vertcat(ca.mtimes(_casadi_sparse(Aeq), x), ca.mtimes(_casadi_sparse(Alin), x), cone))
    obj_c = np.zeros(n)
    obj_c[rho_mask] = -1.0
    f_expr = ca.dot(ca.DM(obj_c), x)
    lbx = np.full(n, -np.inf)
    lbx[rho_mask] = 0.0
    neq, nlin = Aeq.shape[0], Alin.shape[0]
    lbg = np.concatenate([np.zeros(neq), np.full(nlin + nc, -np.inf)])
    ubg = np.concatenate([np.zeros(neq), b[lin_rows], np.zeros(nc)])
    # Jacobian non-zeros: equality and linear rows + cone rows (union of the three w rows' patterns)
    Wb = (abs(W[:nc]) + abs(W[nc:2 * nc]) + abs(W[2 * nc:])).tocsr()
    jac_nnz = int(Aeq.nnz + Alin.nnz + Wb.nnz)
    return {"nlp": {"x": x, "f": f_expr, "g": g_expr}, "lbx": lbx, "ubx": np.full(n, np.inf),
            "lbg": lbg, "ubg": ubg, "n_vars": n, "n_eq": int(neq), "n_ineq": int(nlin + nc),
            "n_ineq_nonlinear": int(nc), "n_constraints": int(neq + nlin + nc), "jac_nnz": jac_nnz,
            "n_eq_rows": neq}


IPOPT_OPTIONS = {"print_level": 0, "sb": "yes", "tol": 1e-10, "constr_viol_tol": 1e-9,
                 "linear_solver": "mumps", "mu_strategy": "adaptive", "max_iter": 500,
                 "hessian_approximation": "exact"}


def suf_profile_nlp(robot: RobotDescription, traj: Trajectory, frame: str | None = None, exclude_legs=(),
                    *, mu=None, tau_max=None, violation_tol: float = VIOLATION_TOL,
                    ipopt_options: dict | None = None) -> SufResult:
    """The paper's NLP Problem 2: one NLP over all mesh points (variables ρ_k, K̄_λk; objective
    max Σ ρ_k) solved with IPOPT through CasADi. Same result type and conventions as `suf_profile`;
    `stats` holds the NLP sizes (n_vars, n_constraints, n_eq, n_ineq, jac_nnz) and IPOPT iterations."""
    import casadi as ca

    t_start = time.perf_counter()
    pb = nlp2_problem(robot, traj, frame, exclude_legs, mu, tau_max, violation_tol)
    inp, status, binding = pb["inp"], pb["status"], pb["binding"]
    out = _empty_out(inp, len(robot.legs), robot.nj, pb["fmargin"], pb["tmargin"])
    iters, solve_only, nlp_status = 0, 0.0, "no variables"
    t0 = time.perf_counter()
    if pb["n_vars"]:
        opts = dict(IPOPT_OPTIONS, **(ipopt_options or {}))
        S = ca.nlpsol("nlp2", "ipopt", pb["nlp"], {"ipopt": opts, "print_time": False})
        build_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        sol = S(x0=np.zeros(pb["n_vars"]), lbx=pb["lbx"], ubx=pb["ubx"], lbg=pb["lbg"], ubg=pb["ubg"])
        solve_only = time.perf_counter() - t0
        st = S.stats()
        iters, nlp_status = int(st.get("iter_count", 0)), str(st.get("return_status", ""))
        _extract_nlp2(robot, pb, sol, out)
        if not st.get("success", False):
            for g in pb["groups"]:
                for k in g.points:
                    status[k] = f"solver: {nlp_status}"
    else:
        build_s = time.perf_counter() - t0
    _binding_names(robot, out, status, binding)
    stats = {"n_vars": pb["n_vars"], "n_constraints": pb["n_constraints"], "n_eq": pb["n_eq"],
             "n_ineq": pb["n_ineq"], "n_ineq_nonlinear": pb["n_ineq_nonlinear"], "jac_nnz": pb["jac_nnz"],
             "nnz": pb["jac_nnz"], "iterations": iters, "return_status": nlp_status}
    timings = {"jacobians_s": inp.jacobian_s, "build_s": pb["build_s"] + build_s, "solve_s": solve_only}
    return SufResult(t=inp.t, frame=pb["frame"], binding=binding, status=status,
                     solve_s=time.perf_counter() - t_start, solver="ipopt", timings=timings, stats=stats,
                     exclude_legs=pb["exclude_legs"], **out)


def _extract_nlp2(robot, pb: dict, sol: dict, out: dict) -> None:
    """Scatter the IPOPT solution of `nlp2_problem` into `out`, with the conic duals recovered from the
    multipliers μ of ‖A x‖²/s² − 1 ≤ 0: dρ/ds = 2 μ rho_scale / s = z0 (linear bounds: μ rho_scale)."""
    xs = np.asarray(sol["x"]).ravel() * pb["dvec"]
    lam_g = np.asarray(sol["lam_g"]).ravel()
    z = np.zeros(pb["R"])
    neq, nlin = pb["n_eq_rows"], len(pb["lin_rows"])
    z[pb["lin_rows"]] = lam_g[neq:neq + nlin] * pb["rho_scale"]
    z[pb["heads_nl"]] = 2.0 * lam_g[neq + nlin:] * pb["rho_scale"] / np.maximum(pb["s_nl"], 1e-300)
    for g, (ro, co) in zip(pb["groups"], pb["offsets"]):
        G = len(g.points)
        _extract(robot, pb["inp"], g, xs[co:co + G * g.nvar].reshape(G, g.nvar),
                 z[ro:ro + G * g.nrows].reshape(G, g.nrows), out)


# ---- leg faults (Fig. 5) -----------------------------------------------------------------------------
def leg_fault_profiles(robot: RobotDescription, traj: Trajectory, frame: str | None = None,
                       solver: str = "clarabel", progress=None, **kwargs) -> LegFaultResult:
    """SUF of the full robot and, per leg, with that leg unable to contribute (its K̄_λ rows and its
    torque changes forced to zero: "torques at their limits, force at the friction boundary").
    weakest_leg: the leg whose fault lowers the mean SUF the most (ties broken by the minimum)."""
    full = suf_profile(robot, traj, frame, (), solver, **kwargs)
    legs = {}
    for leg in robot.legs:
        if progress is not None:
            progress(f"leg fault {leg}")
        legs[leg] = suf_profile(robot, traj, frame, (leg,), solver, **kwargs)
    weakest = min(legs, key=lambda leg: (legs[leg].suf_mean, legs[leg].suf_min))
    return LegFaultResult(full, legs, weakest)
