"""NLP Problem 1: direct transcription with inverse-dynamics defects (paper Sec. 3.2–3.4.1).

Grid: N equal intervals of length h, mesh points (knots) k = 0..N (M = N + 1).
Decision variables, ordered per stage as in eq. 4:
    ξ = {x_0, v_0, τ_0, λ_0, x_1, v_1, τ_1, λ_1, …, x_N, v_N}
    x_k (24) = [base position r (world, m), MRP σ (body->world), 18 joints] (see `mrp`)
    v_k (24) = Pinocchio free-flyer velocity (base linear/angular in the base frame, joint rates)
    τ_k (18) joint torques [N m], λ_k (4 x 3) world-frame foot forces [N] on interval k.
Constraints:
    bounds on x (joints), v (velocity limits), τ (effort limits) (eq. 5–7); v_0 = v_N = 0; x_0 = start;
    dynamics defects on every interval (eq. 12–13):
        f_id(x_k, v_k, (v_{k+1} − v_k)/h, λ_k) − [0₆; τ_k] = 0        (24 rows, full inverse dynamics)
        x_k ⊕ h v_{k+1} − x_{k+1} = 0                                 (24 rows, semi-implicit Euler)
    stance feet at their foothold (eq. 8), forces in the friction pyramid (eq. 9–11), swing forces zero
    (as bounds) and swing feet above the ground; end-effector position / axis constraints at chosen knots.
Objective: none, or h Σ_k w_τ ‖τ_k / τ_max‖² + w_λ ‖λ_k / (m g)‖² ("baseline").

Derivatives: one SX kernel per interval (dynamics) and per knot (kinematics), with exact first and
second derivatives, compiled to C once (`codegen`, cached on disk) and mapped over the grid; the global
sparse Jacobian and Lagrangian Hessian are assembled from the kernel outputs with constant index maps and
handed to the NLP solver (`jac_g`, `hess_lag`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache

import casadi as ca
import numpy as np

from . import mrp
from .codegen import compile_function
from .config import load_config
from .contacts import ContactSchedule, friction_pyramid
from .dynamics import SymbolicDynamics
from .robot import RobotDescription
from .trajectory import Trajectory

NX, NV, NTAU, NFEET = 24, 24, 18, 4
NLAM = 3 * NFEET
NZ_DYN = NX + NV + NTAU + NLAM + NX + NV     # 126: inputs of one interval kernel
NG_DYN = NV + NX                              # 48: ID defect + integration defect
NG_KNOT = 3 * NFEET + 3 + 1                   # 16: feet positions, EE position, EE axis alignment
NP_KNOT = 6                                   # EE axis in the EE frame, target direction in world


# ---- problem description ---------------------------------------------------------------------------
@dataclass
class EndEffectorTarget:
    """At knot `knot`: EE origin within `pos_tol` [m] (per axis) of `position` (world), and/or its
    local `axis` aligned with the world `direction` to within `angle_tol` [rad]."""

    knot: int
    position: np.ndarray | None = None
    pos_tol: float = 0.0
    axis: np.ndarray | None = None
    direction: np.ndarray | None = None
    angle_tol: float = 0.0


@dataclass
class Problem:
    """Everything NLP 1 needs: start state, grid, contact schedule, task targets, objective."""

    robot: RobotDescription
    q_start: np.ndarray                      # (25,) Pinocchio configuration, at rest
    duration: float                          # [s]
    rate_hz: float                           # [Hz]
    schedule: ContactSchedule
    ee_targets: list[EndEffectorTarget] = field(default_factory=list)
    objective: str = "baseline"              # "baseline" | "none"
    swing_clearance: float = 0.05            # [m] foot height at mid-swing (middle 40% of the swing)
    swing_max_height: float = 0.25           # [m] upper bound on the swing foot height
    task: str = ""
    task_params: dict = field(default_factory=dict)
    ee_frame: str | None = None              # default robot.ee_frame

    @property
    def n_intervals(self) -> int:
        return int(round(self.duration * self.rate_hz))

    @property
    def h(self) -> float:
        return self.duration / self.n_intervals


@dataclass
class SolveResult:
    """Outcome of a solve. `trajectory` is the solution, or the last iterate when not successful."""

    success: bool
    status: str
    reason: str
    trajectory: Trajectory | None
    iterations: int
    solve_time_s: float
    stats: dict


class PlanningError(ValueError):
    """A task or problem that cannot be posed (e.g. an unreachable target); `str()` is the reason."""


# ---- kernels ----------------------------------------------------------------------------------------
class Kernels:
    """Per-interval and per-knot SX kernels with exact derivatives, compiled to C (cached).

    Scaling: the NLP's torque and force variables are dimensionless, τ = τ_max ⊙ τ̃ and
    λ = λ_scale λ̃ (λ_scale = m g / 4, a foot's share of the weight), and the inverse-dynamics rows
    are divided by `id_row_scale` (m g for base forces, m g · 1 m for base moments, τ_max for joints),
    so every block of the KKT system is O(1).
    """

    def __init__(self, robot: RobotDescription, ee_frame: str, compile: bool = True):
        dyn = SymbolicDynamics(robot)
        mg = robot.mass * float(np.linalg.norm(robot.model.gravity.linear))
        self.tau_scale = robot.tau_max.copy()
        self.lam_scale = mg / NFEET
        self.id_row_scale = np.concatenate([[mg] * 3, [mg * 1.0] * 3, robot.tau_max])
        z = ca.SX.sym("z", NZ_DYN)
        h = ca.SX.sym("h")
        o = np.cumsum([0, NX, NV, NTAU, NLAM, NX, NV])
        xk, vk, tk, lk, xk1, vk1 = (z[o[i]:o[i + 1]] for i in range(6))
        tau = ca.DM(self.tau_scale) * tk
        tau_all = dyn.rnea_expr(xk, vk, (vk1 - vk) / h, self.lam_scale * lk)
        id_res = (tau_all - ca.vertcat(ca.SX.zeros(6), tau)) / ca.DM(self.id_row_scale)
        g = ca.vertcat(id_res, mrp.integrate_xq(xk, vk1, h) - xk1)
        mu = ca.SX.sym("mu", NG_DYN)
        self.dyn = ca.Function("roloma_dyn", [z, h], [g])
        self.dyn_jac = ca.Function("roloma_dyn_jac", [z, h], [ca.jacobian(g, z)])
        Hd = ca.triu(ca.hessian(ca.dot(mu, g), z)[0])
        self.dyn_hess = ca.Function("roloma_dyn_hess", [z, h, mu], [Hd])

        x = ca.SX.sym("x", NX)
        p = ca.SX.sym("p", NP_KNOT)
        feet = [dyn.frame_placement_expr(x, f)[0] for f in robot.foot_frames]
        pe, Re = dyn.frame_placement_expr(x, ee_frame)
        gk = ca.vertcat(*feet, pe, ca.dot(ca.mtimes(Re, p[0:3]), p[3:6]))
        nu = ca.SX.sym("nu", NG_KNOT)
        self.knot = ca.Function("roloma_knot", [x, p], [gk])
        self.knot_jac = ca.Function("roloma_knot_jac", [x, p], [ca.jacobian(gk, x)])
        self.knot_hess = ca.Function("roloma_knot_hess", [x, p, nu], [ca.triu(ca.hessian(ca.dot(nu, gk), x)[0])])
        if compile:
            # the constraint kernels carry their Jacobian so the NLP's own derivative graphs
            # (built by nlpsol at set-up) exist; the solver itself uses dyn_jac / knot_jac / *_hess
            for name in ("dyn", "knot"):
                setattr(self, name, compile_function(getattr(self, name), with_jacobian=True))
            for name in ("dyn_jac", "dyn_hess", "knot_jac", "knot_hess"):
                setattr(self, name, compile_function(getattr(self, name)))


@lru_cache(maxsize=4)
def kernels_for(robot: RobotDescription, ee_frame: str, compile: bool = True) -> Kernels:
    return Kernels(robot, ee_frame, compile)


def _sp_triplets(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


# ---- the transcription --------------------------------------------------------------------------------
class Transcription:
    """Builds NLP 1 for a `Problem`: index maps, bounds, initial guess, solver."""

    def __init__(self, problem: Problem, kernels: Kernels | None = None):
        self.pb = problem
        rb = problem.robot
        self.robot = rb
        self.N = N = problem.n_intervals
        if N < 2:
            raise PlanningError("need at least two intervals (duration * rate_hz >= 2)")
        self.M = N + 1
        self.h = problem.h
        self.ee_frame = problem.ee_frame or rb.ee_frame
        self.K = kernels or kernels_for(rb, self.ee_frame)
        sched = problem.schedule
        if sched.n_intervals != N or sched.n_feet != NFEET:
            raise PlanningError(f"contact schedule has {sched.n_intervals} intervals / {sched.n_feet} feet, "
                                f"problem has {N} / {NFEET}")
        sched.validate()
        self.stance = sched.stance()
        self._index()
        self._bounds()
        self._knot_rows()
        self._friction_rows()

    # -- variable layout (eq. 4) --
    def _index(self) -> None:
        N = self.N
        stage = NX + NV + NTAU + NLAM
        self.nx = stage * N + NX + NV
        base = np.arange(self.M) * stage
        self.ix = base[:, None] + np.arange(NX)                     # (M, 24)
        self.iv = base[:, None] + NX + np.arange(NV)                # (M, 24)
        self.itau = base[:N, None] + NX + NV + np.arange(NTAU)      # (N, 18)
        self.ilam = base[:N, None] + NX + NV + NTAU + np.arange(NLAM)  # (N, 12)
        self.zdyn = np.hstack([self.ix[:N], self.iv[:N], self.itau, self.ilam,
                               self.ix[1:], self.iv[1:]])           # (N, 126)

    def _bounds(self) -> None:
        rb, pb, N = self.robot, self.pb, self.N
        lb = np.full(self.nx, -np.inf)
        ub = np.full(self.nx, np.inf)
        x0 = mrp.pin_q_to_xq(pb.q_start)
        # base position: generous box; MRP: |σ_i| <= 1.5 keeps away from the 360° singularity
        lo_x = np.concatenate([x0[:3] - [2.0, 2.0, 0.5], -1.5 * np.ones(3), rb.q_lower])
        hi_x = np.concatenate([x0[:3] + [2.0, 2.0, 0.5], 1.5 * np.ones(3), rb.q_upper])
        lb[self.ix] = lo_x
        ub[self.ix] = hi_x
        vmax = np.concatenate([[2.0, 2.0, 2.0, 3.0, 3.0, 3.0], rb.v_max])
        lb[self.iv], ub[self.iv] = -vmax, vmax
        lb[self.itau], ub[self.itau] = -1.0, 1.0            # τ̃ = τ / τ_max
        # swing feet carry no force
        lam_free = np.repeat(self.stance, 3, axis=1)
        lb[self.ilam] = np.where(lam_free, -np.inf, 0.0)
        ub[self.ilam] = np.where(lam_free, np.inf, 0.0)
        # start state and rest at both ends
        lb[self.ix[0]] = ub[self.ix[0]] = x0
        lb[self.iv[0]] = ub[self.iv[0]] = 0.0
        lb[self.iv[N]] = ub[self.iv[N]] = 0.0
        if np.any(x0[6:] < rb.q_lower - 1e-9) or np.any(x0[6:] > rb.q_upper + 1e-9):
            raise PlanningError("start configuration violates the joint limits")
        self.lbx, self.ubx, self.x_start = lb, ub, x0

    # -- knot constraints: stance feet, swing clearance, end-effector targets --
    def _knot_rows(self) -> None:
        pb, sched, N = self.pb, self.pb.schedule, self.N
        kp = sched.knot_phase()                                      # (M, 4)
        rows, lo, hi = [], [], []                                    # rows: (knot, row-in-kernel)
        params = np.zeros((self.M, NP_KNOT))
        for k in range(1, self.M):          # knot 0 is fixed: its constraints are constants
            for f in range(NFEET):
                ph = kp[k, f]
                if ph >= 0:
                    # v_N = 0 makes x_N = x_{N-1}: the rows at N would duplicate those at N-1
                    if k == N and kp[N - 1, f] == ph:
                        continue
                    fh = sched.phases[ph].foothold
                    for a in range(3):
                        rows.append((k, 3 * f + a))
                        lo.append(fh[a])
                        hi.append(fh[a])
                else:
                    s0, s1 = self._swing_span(kp[:, f], k)
                    frac = (k - s0) / max(1, s1 - s0)
                    ground = self._ground_below(f, s0)
                    clear = pb.swing_clearance if 0.3 <= frac <= 0.7 else 0.0
                    rows.append((k, 3 * f + 2))
                    lo.append(ground + clear)
                    hi.append(ground + pb.swing_max_height)
        seen_pos, seen_axis = {}, {}
        for t in pb.ee_targets:
            if not 0 <= t.knot <= N:
                raise PlanningError(f"end-effector target at knot {t.knot} outside 0..{N}")
            if t.knot == 0:
                continue   # checked against the start state by the task
            k = t.knot
            if t.position is not None:
                p = np.asarray(t.position, dtype=float)
                if k == N and N - 1 in seen_pos:
                    if np.max(np.abs(seen_pos[N - 1] - p)) > t.pos_tol + 1e-12:
                        raise PlanningError("end-effector targets at the last two knots differ, but the robot "
                                            "is at rest at the end (v_N = 0): hold the final target")
                    continue
                seen_pos[k] = p
                for a in range(3):
                    rows.append((k, 3 * NFEET + a))
                    lo.append(p[a] - t.pos_tol)
                    hi.append(p[a] + t.pos_tol)
            if t.axis is not None:
                if k == N and N - 1 in seen_axis:
                    continue
                seen_axis[k] = True
                d = np.asarray(t.direction, dtype=float)
                a = np.asarray(t.axis, dtype=float)
                params[k] = np.concatenate([a / np.linalg.norm(a), d / np.linalg.norm(d)])
                rows.append((k, 3 * NFEET + 3))
                lo.append(math.cos(t.angle_tol))
                hi.append(np.inf)
        order = np.lexsort(([r for _, r in rows], [k for k, _ in rows])) if rows else np.array([], int)
        self.knot_rows = np.array(rows, dtype=np.int64).reshape(-1, 2)[order]
        self.knot_lo = np.array(lo)[order] if rows else np.zeros(0)
        self.knot_hi = np.array(hi)[order] if rows else np.zeros(0)
        self.knot_params = params

    @staticmethod
    def _swing_span(col: np.ndarray, k: int) -> tuple[int, int]:
        s0 = k
        while s0 > 0 and col[s0 - 1] < 0:
            s0 -= 1
        s1 = k
        while s1 < len(col) - 1 and col[s1 + 1] < 0:
            s1 += 1
        return s0 - 1, s1 + 1

    def _ground_below(self, foot: int, knot: int) -> float:
        """Height of the foothold the foot left (flat ground assumption for the swing clearance)."""
        kp = self.pb.schedule.knot_phase()
        ph = kp[max(knot, 0), foot]
        if ph < 0:
            ph = max(p for p in kp[:, foot])
        return float(self.pb.schedule.phases[ph].foothold[2])

    # -- friction pyramids (linear in λ) --
    def _friction_rows(self) -> None:
        sched = self.pb.schedule
        ip = sched.interval_phase()
        r, c, val = [], [], []
        n = 0
        for k in range(self.N):
            for f in range(NFEET):
                ph = ip[k, f]
                if ph < 0:
                    continue
                A = friction_pyramid(sched.phases[ph].normal, sched.phases[ph].mu)
                for i in range(5):
                    for a in range(3):
                        r.append(n + i)
                        c.append(self.ilam[k, 3 * f + a])
                        val.append(A[i, a])
                n += 5
        self.n_fric = n
        self.fric = (np.array(r, dtype=np.int64), np.array(c, dtype=np.int64), np.array(val))

    # -- sizes --
    @property
    def n_dyn(self) -> int:
        return self.N * NG_DYN

    @property
    def ng(self) -> int:
        return self.n_dyn + len(self.knot_rows) + self.n_fric

    # -- symbolic NLP with custom derivatives --
    def build(self):
        """Returns (nlp dict, jac_g Function, hess_lag Function, jac nnz)."""
        N, M = self.N, self.M
        X = ca.MX.sym("xi", self.nx)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", self.ng)
        h = self.h
        Zd = ca.reshape(X[self.zdyn.ravel().tolist()], NZ_DYN, N)
        Zk = ca.reshape(X[self.ix.ravel().tolist()], NX, M)
        Pk = ca.DM(self.knot_params.T)
        dyn_map = self.K.dyn.map(N)
        knot_map = self.K.knot.map(M)
        g_dyn = ca.vec(dyn_map(Zd, h))
        kflat = (self.knot_rows[:, 0] * NG_KNOT + self.knot_rows[:, 1]).tolist()
        g_knot = ca.vec(knot_map(Zk, Pk))[kflat] if kflat else ca.MX(0, 1)
        fr, fc, fv = self.fric
        A_fric = ca.DM.triplet(fr.tolist(), fc.tolist(), ca.DM(fv), self.n_fric, self.nx)
        g = ca.vertcat(g_dyn, g_knot, ca.mtimes(A_fric, X))

        # objective
        w = np.zeros(self.nx)
        if self.pb.objective == "baseline":
            cfg = load_config("solver")["nlp1"]["weights"]
            w[self.itau] = cfg["tau"] * h                                  # |τ / τ_max|²
            w[self.ilam] = cfg["lam"] * h * (self.K.lam_scale / (self.robot.mass * 9.81)) ** 2   # |λ / (m g)|²
        elif self.pb.objective != "none":
            raise PlanningError(f"NLP 1 objective must be 'baseline' or 'none', not '{self.pb.objective}'")
        W = ca.DM(w)
        f = ca.dot(W * X, X)

        # ---- Jacobian: kernel nonzeros scattered into the global pattern ----
        spd = self.K.dyn_jac.sparsity_out(0)
        dr, dc = _sp_triplets(spd)
        rows_d = (np.arange(N)[:, None] * NG_DYN + dr[None, :]).ravel()
        cols_d = self.zdyn[:, dc].ravel()
        spk = self.K.knot_jac.sparsity_out(0)
        kr, kc = _sp_triplets(spk)
        # keep the kernel entries whose row is selected at that knot
        sel_rows = {}
        for i, (k, r) in enumerate(self.knot_rows):
            sel_rows[(int(k), int(r))] = i
        rows_k, cols_k, src_k = [], [], []
        nnz_k = spk.nnz()
        for k in range(M):
            for e in range(nnz_k):
                key = (k, int(kr[e]))
                if key in sel_rows:
                    rows_k.append(self.n_dyn + sel_rows[key])
                    cols_k.append(self.ix[k, kc[e]])
                    src_k.append(k * nnz_k + e)
        rows_f = self.n_dyn + len(self.knot_rows) + fr
        all_r = np.concatenate([rows_d, np.array(rows_k, dtype=np.int64), rows_f])
        all_c = np.concatenate([cols_d, np.array(cols_k, dtype=np.int64), fc])
        n_d = rows_d.size
        n_k = len(rows_k)
        Jsp, mapping = ca.Sparsity.triplet(self.ng, self.nx, all_r.tolist(), all_c.tolist(), True)
        mapping = np.asarray(mapping, dtype=np.int64)
        if Jsp.nnz() != all_r.size:
            raise RuntimeError("duplicate Jacobian entries in the transcription (bug)")
        jd = self.K.dyn_jac.map(N)(Zd, h)          # 48 x (126 N), nonzeros block by block
        jk = self.K.knot_jac.map(M)(Zk, Pk)        # 16 x (24 M)
        vals = ca.vertcat(_nonzeros(jd),
                          _nonzeros(jk)[src_k] if src_k else ca.MX(0, 1),
                          ca.DM(fv))
        perm = np.empty_like(mapping)
        perm[mapping] = np.arange(mapping.size)
        J = ca.MX(Jsp, vals[perm.tolist()])
        jac_g = ca.Function("nlp1_jac_g", [X, ca.MX.sym("p", 0)], [g, J], ["x", "p"], ["g", "jac_g_x"])

        # ---- Hessian of the Lagrangian (upper triangle) ----
        lam_full = ca.vertcat(lam_g, 0.0)
        zero_idx = self.ng
        mu_idx = np.arange(self.n_dyn).reshape(N, NG_DYN).T          # (48, N)
        MU = ca.reshape(lam_full[mu_idx.T.ravel().tolist()], NG_DYN, N)
        nu_idx = np.full((M, NG_KNOT), zero_idx, dtype=np.int64)
        for i, (k, r) in enumerate(self.knot_rows):
            nu_idx[k, r] = self.n_dyn + i
        NU = ca.reshape(lam_full[nu_idx.ravel().tolist()], NG_KNOT, M)
        hd = self.K.dyn_hess.map(N)(Zd, h, MU)
        hk = self.K.knot_hess.map(M)(Zk, Pk, NU)
        hdr, hdc = _sp_triplets(self.K.dyn_hess.sparsity_out(0))
        hkr, hkc = _sp_triplets(self.K.knot_hess.sparsity_out(0))
        gr_d = self.zdyn[:, hdr].ravel()
        gc_d = self.zdyn[:, hdc].ravel()
        gr_k = self.ix[:, hkr].ravel()
        gc_k = self.ix[:, hkc].ravel()
        obj_idx = np.nonzero(w)[0]
        r_all = np.concatenate([gr_d, gr_k, obj_idx])
        c_all = np.concatenate([gc_d, gc_k, obj_idx])
        lo_, hi_ = np.minimum(r_all, c_all), np.maximum(r_all, c_all)
        Hsp, hmap = ca.Sparsity.triplet(self.nx, self.nx, lo_.tolist(), hi_.tolist(), True)
        hmap = np.asarray(hmap, dtype=np.int64)
        S = ca.DM(ca.Sparsity.triplet(Hsp.nnz(), r_all.size, hmap.tolist(), list(range(r_all.size))),
                  np.ones(r_all.size).tolist())
        hvals = ca.vertcat(_nonzeros(hd), _nonzeros(hk), lam_f * ca.DM(2.0 * w[obj_idx]))
        H = ca.MX(Hsp, ca.mtimes(S, hvals))
        hess_lag = ca.Function("nlp1_hess_lag", [X, ca.MX.sym("p", 0), lam_f, lam_g], [H],
                               ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        nlp = {"x": X, "f": f, "g": g}
        self.jac_nnz = Jsp.nnz()
        self.hess_nnz = Hsp.nnz()
        return nlp, jac_g, hess_lag

    def bounds_g(self) -> tuple[np.ndarray, np.ndarray]:
        lbg = np.concatenate([np.zeros(self.n_dyn), self.knot_lo, np.full(self.n_fric, -np.inf)])
        ubg = np.concatenate([np.zeros(self.n_dyn), self.knot_hi, np.zeros(self.n_fric)])
        return lbg, ubg

    # -- initial guess --
    def initial_guess(self, guess: Trajectory | None = None) -> np.ndarray:
        """Static standing guess (start pose, gravity-compensating torques and forces) or a trajectory."""
        z = np.zeros(self.nx)
        if guess is not None and guess.n_intervals == self.N:
            for k in range(self.M):
                z[self.ix[k]] = mrp.pin_q_to_xq(guess.q[k])
                z[self.iv[k]] = guess.v[k]
            z[self.itau] = guess.tau / self.K.tau_scale
            z[self.ilam] = guess.lam.reshape(self.N, NLAM) / self.K.lam_scale
        else:
            tau, lam = static_torques_forces(self.robot, self.pb.q_start, self.stance)
            z[self.ix] = self.x_start
            z[self.itau] = tau / self.K.tau_scale
            z[self.ilam] = lam.reshape(self.N, NLAM) / self.K.lam_scale
        return np.clip(z, self.lbx, self.ubx)

    # -- result --
    def unpack(self, z: np.ndarray, stats: dict) -> Trajectory:
        pb, rb = self.pb, self.robot
        q = np.array([mrp.xq_to_pin_q(z[self.ix[k]]) for k in range(self.M)])
        v = z[self.iv]
        meta = {
            "task": pb.task, "task_params": pb.task_params, "rate_hz": pb.rate_hz, "duration": pb.duration,
            "objective": pb.objective, "mu": [p.mu for p in pb.schedule.phases][0] if pb.schedule.phases else None,
            "tau_max": rb.tau_max.tolist(), "armature": rb.armature.tolist(),
            "joint_names": list(rb.joint_names), "feet": list(rb.foot_frames), "legs": list(rb.legs),
            "ee_frame": self.ee_frame,
            "stance_phases": [{"foot": p.foot, "start": p.start, "end": p.end, "foothold": p.foothold.tolist(),
                               "normal": p.normal.tolist(), "mu": p.mu} for p in pb.schedule.phases],
            "ee_targets": [{"knot": t.knot, "position": None if t.position is None else np.asarray(t.position).tolist(),
                            "pos_tol": t.pos_tol,
                            "axis": None if t.axis is None else np.asarray(t.axis).tolist(),
                            "direction": None if t.direction is None else np.asarray(t.direction).tolist(),
                            "angle_tol": t.angle_tol} for t in pb.ee_targets],
            "solver": stats,
        }
        t = np.arange(self.M) * self.h
        tau = z[self.itau] * self.K.tau_scale
        lam = z[self.ilam].reshape(self.N, NFEET, 3) * self.K.lam_scale
        return Trajectory(t, q, v, tau, lam, self.stance, meta)


def _nonzeros(m: ca.MX) -> ca.MX:
    """The structural nonzeros of a sparse MX as a dense column (column-major order)."""
    return m.nz[:]


def static_torques_forces(robot: RobotDescription, q: np.ndarray, stance: np.ndarray):
    """Torques (N, 18) and foot forces (N, 4, 3) holding configuration q at rest on each interval's
    stance feet: minimum-norm forces balancing the base rows of the gravity wrench (Pinocchio)."""
    import pinocchio as pin

    m, d = robot.model, robot.model.createData()
    g = pin.computeGeneralizedGravity(m, d, q)
    pin.computeJointJacobians(m, d, q)
    pin.framesForwardKinematics(m, d, q)
    Js = [pin.getFrameJacobian(m, d, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)[:3] for f in robot.foot_frames]
    N = stance.shape[0]
    tau = np.zeros((N, NTAU))
    lam = np.zeros((N, NFEET, 3))
    cache = {}
    for k in range(N):
        key = tuple(stance[k])
        if key not in cache:
            feet = [f for f in range(NFEET) if stance[k, f]]
            Jc = np.vstack([Js[f] for f in feet])                 # (3 nf, 24)
            A = Jc[:, :6].T                                       # base rows
            # minimum-norm forces with a preference for vertical forces
            sol, *_ = np.linalg.lstsq(A, g[:6], rcond=None)
            full = np.zeros((NFEET, 3))
            for i, f in enumerate(feet):
                full[f] = sol[3 * i:3 * i + 3]
            t = g[6:] - Jc[:, 6:].T @ sol
            cache[key] = (t, full)
        tau[k], lam[k] = cache[key]
    return tau, lam


# ---- solving ----------------------------------------------------------------------------------------------
class _Progress(ca.Callback):
    """IPOPT iteration callback: prints / forwards one line per iteration."""

    def __init__(self, nx: int, ng: int, lbg, ubg, sink, every: int = 1):
        ca.Callback.__init__(self)
        self.nx_, self.ng_ = nx, ng
        self.lbg, self.ubg = lbg, ubg
        self.sink = sink
        self.it = 0
        self.t0 = time.perf_counter()
        self.every = every
        self.construct("roloma_progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx_)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng_)
        if n == "f":
            return ca.Sparsity.dense(1)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        f = float(arg[ca.nlpsol_out().index("f")])
        viol = float(np.max(np.concatenate([[0.0], self.lbg - g, g - self.ubg])))
        if self.sink is not None and self.it % self.every == 0:
            self.sink(self.it, f, viol, time.perf_counter() - self.t0)
        self.it += 1
        return [0]


def print_progress(it: int, f: float, viol: float, elapsed: float) -> None:
    """Default progress sink: one line per iteration."""
    if it % 10 == 0:
        print(f"{'iter':>5} {'objective':>13} {'constr viol':>12} {'time [s]':>9}", flush=True)
    print(f"{it:5d} {f:13.6e} {viol:12.3e} {elapsed:9.2f}", flush=True)


def solver_options(name: str = "ipopt", overrides: dict | None = None) -> dict:
    """Solver options from config/solver.yaml (`nlp1.<solver>`), with overrides."""
    cfg = load_config("solver")["nlp1"]
    opts = dict(cfg.get(name, {}) or {})
    opts.update(overrides or {})
    return opts


def solve(problem: Problem, guess: Trajectory | None = None, solver: str | None = None,
          options: dict | None = None, progress=print_progress, kernels: Kernels | None = None) -> SolveResult:
    """Solve NLP 1. `progress(it, f, viol, elapsed)` is called per iteration (None: silent).

    solver: a CasADi nlpsol plugin ("ipopt" default from config; "fatrop" / "sqpmethod" also accepted,
    see README). Never raises for a solver failure: returns `success=False` with status and reason and
    the last iterate as `trajectory`. Raises PlanningError for a problem that cannot be posed.
    """
    t_build = time.perf_counter()
    tr = Transcription(problem, kernels)
    nlp, jac_g, hess_lag = tr.build()
    lbg, ubg = tr.bounds_g()
    name = solver or load_config("solver")["nlp1"].get("solver", "ipopt")
    plugin_opts = solver_options(name, options)
    opts = {"jac_g": jac_g, "hess_lag": hess_lag, "print_time": False, "calc_lam_p": False}
    if name == "ipopt":
        opts["ipopt"] = plugin_opts
    else:
        opts.update(plugin_opts)
    if progress is not None:
        cb = _Progress(tr.nx, tr.ng, lbg, ubg, progress)
        opts["iteration_callback"] = cb
    S = ca.nlpsol("nlp1", name, nlp, opts)
    build_s = time.perf_counter() - t_build
    z0 = tr.initial_guess(guess)
    t0 = time.perf_counter()
    sol = S(x0=z0, lbx=tr.lbx, ubx=tr.ubx, lbg=lbg, ubg=ubg)
    wall = time.perf_counter() - t0
    st = S.stats()
    z = np.asarray(sol["x"]).ravel()
    status = str(st.get("return_status", "unknown"))
    success = bool(st.get("success", False))
    iters = int(st.get("iter_count", -1))
    stats = {"solver": name, "status": status, "success": success, "iterations": iters,
             "solve_s": wall, "build_s": build_s, "n_vars": tr.nx, "n_constraints": tr.ng,
             "jac_nnz": tr.jac_nnz, "hess_nnz": tr.hess_nnz, "objective": float(sol["f"]),
             "t_proc_nlp_f": st.get("t_proc_nlp_f"), "t_proc_nlp_jac_g": st.get("t_proc_nlp_jac_g"),
             "t_proc_nlp_hess_l": st.get("t_proc_nlp_hess_l"), "t_wall_total": st.get("t_wall_total")}
    traj = tr.unpack(z, stats)
    reason = "" if success else f"solver did not converge: {status} after {iters} iterations"
    return SolveResult(success, status, reason, traj, iters, wall, stats)
