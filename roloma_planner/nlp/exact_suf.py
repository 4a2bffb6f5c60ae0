"""The exact SUF: the smallest force, from any direction, that the robot cannot counteract (paper
Sec. 3.4.2 in words), without the paper's linear-response bound.

At one mesh point the forces f (world, N, on the origin of a frame) that the robot can resist form a
polytope F: the projection onto f of {(f, Δλ, Δτ): the equations of motion with v̇ kept (base rows
J_sbᵀ Δλ + J_ebᵀ f = 0, joint rows Δτ = −(J_sjᵀ Δλ + J_ejᵀ f)), the torque bounds |τ + Δτ| ≤ τ_max, the
friction pyramids A (λ + Δλ) ≤ 0 of the stance feet, zero force on swing feet}. Any admissible response
is allowed, one per force. The exact SUF is F's inradius about the origin: the radius of the largest
ball of forces the robot resists. (The paper's NLP 2, `robustness.suf_profile`, asks one linear response
Δλ = K̄ f for every force of the ball: a lower bound of this value.)

Method (exact up to the LP tolerance): support-function LPs h(u) = max u·f over F (HiGHS simplex,
warm-started, only the objective changes) give points of F; their convex hull H ⊂ F. Take H's facet
nearest to the origin (unit normal n, distance d). If h(n) = d, that facet lies on F's boundary, so
F's inradius is d exactly (H ⊂ F gives ≥ d; the supporting plane at d gives ≤ d); otherwise the LP's
point joins the hull and the step repeats. The certificate is the worst direction n and the
constraints binding in the LP of direction n (their duals).
"""
from __future__ import annotations

import math
import os
import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from roloma_planner.model.contacts import FACE_NAMES, PYRAMID_ROWS
from roloma_planner.model.robot import RobotDescription
from roloma_planner.nlp.robustness import VIOLATION_TOL, classify_mesh_points, suf_inputs
from roloma_planner.requests import SufStats
from roloma_planner.trajectory import Trajectory

FORCE_BOUND = 1e5            # [N] box on f in the LPs (only to keep them bounded; never binding)
START_DIRECTIONS = np.vstack([np.eye(3), -np.eye(3),
                              np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)]) / math.sqrt(3)])


@dataclass
class ExactSufResult(SufStats):
    """The exact SUF per mesh point: value [N], worst direction (unit, world) and binding constraints."""

    t: np.ndarray                       # (M,) [s]
    suf: np.ndarray                     # (M,) [N]
    frame: str
    direction: np.ndarray               # (M, 3) the force direction the robot is weakest in
    binding: list[str]                  # per point: the constraints binding in that direction
    status: list[str]                   # "optimal", "violated", "faulted frame"
    lps: np.ndarray                     # (M,) support LPs solved per point
    solve_s: float                      # [s] wall time of the whole profile
    exclude_legs: tuple[str, ...] = ()
    timings: dict = field(default_factory=dict)
    legs: dict = field(default_factory=dict)          # leg -> ExactSufResult with that leg faulted (if asked)
    facets: dict = field(default_factory=dict)        # (with keep_facets) mesh point -> (unit normals (m, 3), distances
                                                      # (m,) [N]) of its final hull, nearest first (`inradius`)


_HIGHS_STARTED = False


def _new_highs():
    """A silent HiGHS instance. HiGHS prints a banner to the process's stdout (file descriptor 1) when the
    first instance is created; that would corrupt a command's JSON output, so fd 1 points to /dev/null then."""
    global _HIGHS_STARTED
    import highspy

    if _HIGHS_STARTED:
        h = highspy.Highs()
    else:
        sys.stdout.flush()
        saved, null = os.dup(1), os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, 1)
            h = highspy.Highs()
        finally:
            os.dup2(saved, 1)
            os.close(saved)
            os.close(null)
        _HIGHS_STARTED = True
    for key, val in (("output_flag", False), ("presolve", "off"), ("simplex_strategy", 4)):
        h.setOptionValue(key, val)
    return h


class SupportLP:
    """h(u) = max u·x[-3:] subject to row_lo <= A x <= row_hi, col_lo <= x <= col_hi (HiGHS, simplex
    warm-started from the previous basis: only the objective changes between calls). The last three
    variables are the force f."""

    def __init__(self, A: np.ndarray, row_lo, row_hi, col_lo, col_hi):
        import highspy

        n = A.shape[1]
        lp = highspy.HighsLp()
        lp.num_col_, lp.num_row_ = n, A.shape[0]
        lp.col_cost_ = np.zeros(n)
        lp.col_lower_, lp.col_upper_ = np.asarray(col_lo, float), np.asarray(col_hi, float)
        lp.row_lower_, lp.row_upper_ = np.asarray(row_lo, float), np.asarray(row_hi, float)
        col, row = np.nonzero(A.T)                      # column-wise (CSC) non-zeros of the dense A
        lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
        lp.a_matrix_.start_ = np.searchsorted(col, np.arange(n + 1)).astype(np.int32)
        lp.a_matrix_.index_ = row.astype(np.int32)
        lp.a_matrix_.value_ = A[row, col]
        lp.sense_ = highspy.ObjSense.kMaximize
        self.h = _new_highs()
        self.h.passModel(lp)
        self.f_cols = np.arange(n - 3, n, dtype=np.int32)
        self.calls = 0

    def __call__(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(h(u), the maximiser's force f) for a unit direction u."""
        self.h.changeColsCost(3, self.f_cols, np.asarray(u, dtype=float))
        self.h.run()
        self.calls += 1
        f = np.array(self.h.getSolution().col_value[-3:])
        return float(np.dot(u, f)), f

    def row_duals(self) -> np.ndarray:
        return np.array(self.h.getSolution().row_dual)


def inradius(support, tol: float = 1e-7, max_lps: int = 400, hint: np.ndarray | None = None,
             facets: list | None = None) -> tuple[float, np.ndarray, np.ndarray]:
    """(r, n, key directions): the radius of the largest ball about the origin inside the convex polytope
    whose support function is `support(u) -> (h(u), maximiser)`, the unit normal n of the facet at
    distance r, and the directions whose maximisers are the final hull's vertices (the `hint` for a
    neighbouring polytope: its first LPs, warm and already spread where it matters; without a hint the 14
    start directions). r = 0 if the origin is not strictly inside. Exact up to `tol` (relative, at least
    absolute 1e-9 N); after `max_lps` support LPs without convergence, the certified lower bound (the inradius of
    the support points' hull) with a RuntimeWarning giving the bracket. `facets`: a list that, on convergence, gets
    the final hull's facets as (unit normals (m, 3), distances (m,) [N]) nearest first; the hull lies inside the
    polytope, so each distance is at most the polytope's support in that normal."""
    from scipy.spatial import QhullError

    points, dirs = [], []
    add = _support_points(support, tol, points, dirs)
    widened = hint is None
    if not add(START_DIRECTIONS if hint is None else hint):
        return 0.0, dirs[0].copy(), np.array(dirs)
    hull, joggle = None, False
    while len(points) < max_lps:
        try:
            if hull is None:                                     # n·x + e <= 0 inside, |n| = 1
                hull = _hull(np.array(points), joggle)
            eq = hull.equations
            i = int(np.argmin(-eq[:, 3]))
            n, d = eq[i, :3].copy(), float(-eq[i, 3])
        except QhullError:
            if not joggle and len(points) >= 4:
                # support points of one facet of F are coplanar: qhull's incremental merging can fail on
                # them; joggled input (perturbed ~1e-11 relative, far below `tol`) always gives a hull
                joggle, hull = True, None
                continue
            n, d = START_DIRECTIONS[0].copy(), 0.0               # flat: too few points, or F has no interior
        if d <= 0.0:                                             # the hull does not enclose the origin yet
            if widened:
                return 0.0, n, n[None, :]
            widened, hull = True, None
            if not add(START_DIRECTIONS):
                return 0.0, dirs[0].copy(), np.array(dirs)
            continue
        hn, p = support(n)
        if hn <= d + tol * max(1.0, d):
            if facets is not None:
                order = np.argsort(-eq[:, 3])
                facets.append((eq[order, :3].copy(), -eq[order, 3]))
            return d, n, np.array(dirs)[hull.vertices]
        points.append(p)
        dirs.append(n)
        if joggle:
            hull = None                                          # rebuilt (joggled hulls are not incremental)
        else:
            try:
                hull.add_points(p[None, :])
            except QhullError:
                joggle, hull = True, None
    # out of LPs: the support points' hull lies inside the polytope, so its inradius d is a certified lower bound,
    # and every support value h(u) an upper one; the lower end is returned, never a value above the truth
    hull = _hull(np.array(points), True)
    i = int(np.argmin(-hull.equations[:, 3]))
    n, d = hull.equations[i, :3].copy(), max(0.0, float(-hull.equations[i, 3]))
    upper = min(float(np.dot(u, p)) for u, p in zip(dirs, points))
    warnings.warn(f"exact SUF: not converged after {max_lps} LPs; certified bracket [{d:.4g}, {upper:.4g}] N, "
                  "the lower end is returned", RuntimeWarning, stacklevel=2)
    return d, n, np.array(dirs)[hull.vertices]


def _support_points(support, tol: float, points: list, dirs: list):
    """add(directions) -> bool: append the support points of `directions` (and the directions) to the
    lists; False, with `dirs` = [that direction], at the first u with h(u) <= tol (origin not inside)."""
    def add(directions) -> bool:
        for u in directions:
            hu, p = support(u)
            if hu <= tol:
                dirs[:] = [u]
                return False
            points.append(p)
            dirs.append(u)
        return True

    return add


def _hull(points: np.ndarray, joggle: bool):
    from scipy.spatial import ConvexHull

    return ConvexHull(points, qhull_options="QJ") if joggle else ConvexHull(points, incremental=True)


def _point_lp(robot: RobotDescription, inp, k: int, adapt: np.ndarray, joints_free: np.ndarray):
    """The support LP of mesh point k over x = [Δλ of the adaptable feet (3 each), f (3)] and its row
    names: base rows = 0, joint rows (Δτ) within the torque bounds (= 0 for a faulted leg's joints),
    friction rows A Δλ <= -A λ (margins clamped at 0)."""
    nb, nv = robot.n_base, robot.nv
    feet = [int(f) for f in np.flatnonzero(adapt)]
    ns = len(feet)
    G = np.hstack([inp.Js[k][feet].reshape(3 * ns, nv).T, inp.Je[k].T]) if ns else inp.Je[k].T.copy()
    tau, tmax = inp.tau[k], inp.tau_max
    dtau_lo = np.where(joints_free, np.minimum(-tmax - tau, 0.0), 0.0)      # bounds of Δτ
    dtau_hi = np.where(joints_free, np.maximum(tmax - tau, 0.0), 0.0)
    # Δτ = −(J_sjᵀ Δλ + J_ejᵀ f) (Sᵀ Δτ + J_sᵀ Δλ + J_eᵀ f = 0): the joint rows lie in [−Δτ_hi, −Δτ_lo]
    rows, his, names = [G], [np.zeros(nb), -dtau_lo], [f"base {i}" for i in range(nb)]
    names += [f"torque {j}" for j in robot.joint_names]
    for p, f in enumerate(feet):
        A = inp.A[k, f]
        r = np.zeros((PYRAMID_ROWS, 3 * ns + 3))
        r[:, 3 * p:3 * p + 3] = A
        rows.append(r)
        his.append(np.maximum(-A @ inp.lam[k, f], 0.0))
        names += [f"friction {robot.legs[f]} {face}" for face in FACE_NAMES]
    A = np.vstack(rows)
    nfr = A.shape[0] - nv
    lo = np.concatenate([np.zeros(nb), -dtau_hi, np.full(nfr, -np.inf)])
    hi = np.concatenate(his)
    col = np.full(3 * ns + 3, np.inf)
    col[-3:] = FORCE_BOUND
    return SupportLP(A, lo, hi, -col, col), names


def _binding(lp: SupportLP, names: list[str], nb: int, tol: float = 1e-9) -> str:
    """The constraints with a nonzero dual in the last LP (the worst direction's), strongest first."""
    y = np.abs(lp.row_duals())
    y[:nb] = 0.0                                  # the base rows are equalities: always active
    order = [int(i) for i in np.argsort(-y) if y[i] > tol * max(1.0, y.max())]
    return ", ".join(names[i] for i in order)


def exact_suf_profile(robot: RobotDescription, traj: Trajectory, frame: str | None = None, exclude_legs=(),
                      *, mu: float | None = None, tau_max=None, tol: float = 1e-7,
                      violation_tol: float = VIOLATION_TOL, keep_facets: bool = False) -> ExactSufResult:
    """The exact SUF [N] at every mesh point of `traj` for a force on the origin of `frame` (default the
    end effector). exclude_legs: legs whose contact force and motors cannot adapt (a leg fault). Mesh
    points whose current λ or τ violate a constraint, or whose frame a faulted leg moves, get 0 (status
    and binding as `robustness.suf_profile`). `keep_facets`: also return every point's final hull facets (`facets`).
    Raises ValueError for an unknown frame or leg."""
    t0 = time.perf_counter()
    frame = frame or robot.ee_frame
    robot.frame_id(frame)
    inp = suf_inputs(robot, traj, frame, mu, tau_max)
    _, _, status, binding, groups, joints = classify_mesh_points(robot, inp, exclude_legs, violation_tol)
    M = traj.t.shape[0]
    out = {"suf": np.zeros(M), "direction": np.zeros((M, 3)), "lps": np.zeros(M, dtype=int), "binding": binding,
           "build_s": 0.0, "solve_s": 0.0, "facets": {} if keep_facets else None}
    joints_free = np.zeros(robot.nj, dtype=bool)
    joints_free[joints] = True
    for run in groups.items():      # the consecutive mesh points of one stance: one warm-started chain
        _solve_run(robot, inp, run, joints_free, tol, out)
    timings = {"jacobians_s": inp.jacobian_s, "build_s": out["build_s"], "solve_s": out["solve_s"]}
    return ExactSufResult(traj.t.copy(), out["suf"], frame, out["direction"], binding, status, out["lps"],
                          time.perf_counter() - t0, tuple(exclude_legs), timings, facets=out["facets"] or {})


def _solve_run(robot, inp, run, joints_free, tol: float, out: dict) -> None:
    """The exact SUF at the consecutive mesh points of `run` (stance feet, points), each warm-started with
    its predecessor's worst facet; results written into `out`."""
    feet, points = run
    adapt = np.zeros(len(robot.legs), dtype=bool)
    adapt[list(feet)] = True
    hint = basis = None
    for k in points:
        tb = time.perf_counter()
        lp, names = _point_lp(robot, inp, k, adapt, joints_free)
        if basis is not None:           # the neighbour's optimal basis: same structure, a warm first solve
            lp.h.setBasis(basis)
        ts = time.perf_counter()
        facets = [] if out["facets"] is not None else None
        # neighbours share their worst facet: the hint
        out["suf"][k], out["direction"][k], hint = inradius(lp, tol, hint=hint, facets=facets)
        if facets:
            out["facets"][k] = facets[0]
        out["binding"][k] = _binding(lp, names, robot.n_base)
        out["lps"][k] = lp.calls
        basis = lp.h.getBasis()
        out["build_s"] += ts - tb
        out["solve_s"] += time.perf_counter() - ts


# ---- the vertex radius: NLP 3's exact-robust variables of a given trajectory ---------------------------------
@dataclass
class VertexRadiusResult:
    """Per mesh point the largest r with every force r d_v (d_v the vertices of `directions.sphere_vertices`)
    resisted, each with its own response: r (M,) [N] and the responses (M, n_feet, 3, V) [N] (world foot-force
    changes; zero for swing feet). The exact SUF lies in [ratio r, r]."""

    t: np.ndarray
    r: np.ndarray
    responses: np.ndarray
    vertices: int
    ratio: float


def vertex_radius_profile(robot: RobotDescription, traj: Trajectory, vertices: int, frame: str | None = None,
                          *, mu: float | None = None, tau_max=None,
                          violation_tol: float = VIOLATION_TOL) -> VertexRadiusResult:
    """The vertex radius of `traj` at every mesh point (one LP per point, HiGHS): what the exact-robust NLP 3
    maximises (the same rows: every vertex's response for the base, friction and leg torques; the arm's torques
    for the whole ball of radius r), so the baseline's value is a feasible warm start and a per-point floor for it."""
    from scipy.optimize import linprog
    from scipy.sparse import block_diag, csr_matrix, hstack

    from roloma_planner.nlp.directions import inscribed_ratio, sphere_vertices
    from roloma_planner.nlp.transcription import CONE_EPS

    frame = frame or robot.ee_frame
    robot.frame_id(frame)
    inp = suf_inputs(robot, traj, frame, mu, tau_max)
    _, _, _, _, groups, joints = classify_mesh_points(robot, inp, (), violation_tol)
    D = sphere_vertices(vertices)
    M, nf = traj.t.shape[0], len(robot.legs)
    r = np.zeros(M)
    resp = np.zeros((M, nf, 3, vertices))
    joints_free = np.zeros(robot.nj, dtype=bool)
    joints_free[joints] = True
    arm = np.array(robot.arm_joint_indices, dtype=int)
    ratio = inscribed_ratio(vertices)
    eps = CONE_EPS[1]                     # [N m] NLP 3's smoothing of the arm's torque norms
    for feet, points in groups.items():
        adapt = np.zeros(nf, dtype=bool)
        adapt[list(feet)] = True
        ns = len(feet)
        for k in points:
            lp, _ = _point_lp(robot, inp, k, adapt, joints_free)
            A, lo, hi = _lp_rows(lp)
            # the arm's torques depend on the force alone: the whole ball of radius r, as NLP 3's ball rows
            keep = np.ones(A.shape[0], dtype=bool)
            keep[robot.n_base + arm] = False
            A, lo, hi = A[keep], lo[keep], hi[keep]
            je = np.sqrt(np.sum(inp.Je[k][:, robot.n_base + arm] ** 2, axis=0) + eps ** 2)
            r_arm = float(np.min(np.maximum(inp.tau_max[arm] - np.abs(inp.tau[k, arm]), 0.0) / je))
            A_resp, A_f = A[:, :3 * ns], A[:, 3 * ns:]
            # x = [Δλ for vertex 0, ..., Δλ for vertex V-1, r]: vertex v's rows are A_resp Δλ_v + (A_f d_v) r
            big = hstack([block_diag([csr_matrix(A_resp)] * vertices),
                          csr_matrix(np.concatenate([A_f @ d for d in D]).reshape(-1, 1))]).tocsr()
            lo_all, hi_all = np.tile(lo, vertices), np.tile(hi, vertices)
            fin_hi, fin_lo = np.isfinite(hi_all), np.isfinite(lo_all)
            A_ub = csr_matrix(np.vstack([big[fin_hi].toarray(), -big[fin_lo].toarray()]))
            b_ub = np.concatenate([hi_all[fin_hi], -lo_all[fin_lo]])
            c = np.zeros(big.shape[1])
            c[-1] = -1.0
            bounds = [(None, None)] * (big.shape[1] - 1) + [(0.0, min(FORCE_BOUND, r_arm))]
            sol = linprog(c, A_ub=A_ub, b_ub=b_ub, bounds=bounds, method="highs")
            if sol.status != 0:
                continue
            r[k] = sol.x[-1]
            x = sol.x[:-1].reshape(vertices, ns, 3)
            resp[k, list(feet)] = np.transpose(x, (1, 2, 0))
    return VertexRadiusResult(traj.t.copy(), r, resp, vertices, ratio)



def _lp_rows(lp: SupportLP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The dense rows and row bounds of a support LP (as passed to HiGHS)."""
    m = lp.h.getLp()
    n, R = m.num_col_, m.num_row_
    A = np.zeros((R, n))
    start, index, value = (np.asarray(a) for a in (m.a_matrix_.start_, m.a_matrix_.index_, m.a_matrix_.value_))
    for j in range(n):
        A[index[start[j]:start[j + 1]], j] = value[start[j]:start[j + 1]]
    return A, np.asarray(m.row_lower_), np.asarray(m.row_upper_)
