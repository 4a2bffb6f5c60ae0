"""NLP Problem 1: direct transcription with inverse-dynamics defects (paper Sec. 3.2–3.4.1).

Grid: N equal intervals of length h, mesh points (knots) k = 0..N (M = N + 1).
Decision variables, ordered per stage as in eq. 4:
    ξ = {x_0, v_0, τ_0, λ_0, x_1, v_1, τ_1, λ_1, …, x_N, v_N}
    x_k (nx = 24) = [base position r (world, m), MRP σ (body->world), 18 joints] (see `mrp`)
    v_k (nv = 24) = Pinocchio free-flyer velocity (base linear/angular in the base frame, joint rates)
    τ_k (n_tau = 18) joint torques [N m], λ_k (4 x 3) world-frame foot forces [N] on interval k.
    (Sizes for this robot; the code takes them from `layout.Layout.of(robot)`.)
Constraints:
    bounds on x (joints), v (velocity limits), τ (effort limits) (eq. 5–7); v_0 = v_N = 0; x_0 = start;
    dynamics defects on every interval (eq. 12–13):
        f_id(x_k, v_k, (v_{k+1} − v_k)/h, λ_k) − [0₆; τ_k] = 0        (nv rows, full inverse dynamics)
        x_k ⊕ h v_{k+1} − x_{k+1} = 0                                 (nx rows, semi-implicit Euler)
    stance feet at their foothold (eq. 8), forces in the friction pyramid (eq. 9–11), swing forces zero
    (as bounds) and swing feet above the ground; end-effector position / axis constraints at chosen knots.
Objective: none, or h Σ_k w_τ ‖τ_k / τ_max‖² + w_λ ‖λ_k / (m g)‖² ("baseline").

NLP Problem 3 ("robust", Sec. 3.4.3) adds per interval the SUF ρ_k ≥ 0 and the gain matrix K̄_λk
(3 per foot x 3; rows of swing feet fixed to zero, Sec. 3.5) with, for the disturbance frame e,
    J_s^base(q_k)ᵀ K̄_λk + J_e^base(q_k)ᵀ ρ_k = 0                                     (eq. 18)
    a_iᵀ λ_k,f + ‖K̄_λk,fᵀ a_i‖ ≤ 0   for every pyramid row a_i of stance foot f        (eq. 16)
    ±τ_k,j + ‖K̄_τk[j]‖ ≤ τ_max,j,  K̄_τk = −(J_s^limbsᵀ K̄_λk + J_e^limbsᵀ ρ_k)          (eq. 19)
with the norms smoothed as sqrt(‖x‖² + ε²) (differentiable, non-degenerate at x = 0, conservative
by ε); objective max (1/N) Σ_k ρ_k (eq. 22), optionally with a small torque/force regularisation.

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

from roloma_planner.model import mrp
from roloma_planner.nlp.codegen import compile_function
from roloma_planner.nlp.solver_settings import ROBUST_FORMULATIONS, load_solver_settings
from roloma_planner.model.contacts import FACE_NAMES, PYRAMID_ROWS, ContactSchedule, friction_pyramid
from roloma_planner.model.dynamics import SymbolicDynamics
from roloma_planner.model.robot import RobotDescription
from roloma_planner.model.statics import static_torques_forces
from roloma_planner.nlp.layout import SPACE_DIM, Layout
from roloma_planner.trajectory import Trajectory


# ---- problem description ---------------------------------------------------------------------------
@dataclass
class EndEffectorTarget:
    """At knot `knot`: EE origin within `pos_tol` [m] (per axis) of `position` (world), and/or its
    local `axis` aligned with the world `direction` to within `angle_tol` [rad] (mode "align"), or
    perpendicular to it to within `angle_tol` (mode "perpendicular", e.g. a grasp around a bar)."""

    knot: int
    position: np.ndarray | None = None
    pos_tol: float = 0.0
    axis: np.ndarray | None = None
    direction: np.ndarray | None = None
    angle_tol: float = 0.0
    mode: str = "align"


@dataclass
class Problem:
    """Everything NLP 1 needs: start state, grid, contact schedule, task targets, objective."""

    robot: RobotDescription
    q_start: np.ndarray                      # (25,) Pinocchio configuration, at rest
    duration: float                          # [s]
    rate_hz: float                           # [Hz]
    schedule: ContactSchedule
    ee_targets: list[EndEffectorTarget] = field(default_factory=list)
    objective: str = "baseline"              # "baseline" | "none" | "robust" (NLP 3)
    swing_clearance: float = 0.05            # [m] foot height at mid-swing (middle 40% of the swing)
    swing_max_height: float = 0.25           # [m] upper bound on the swing foot height
    task: str = ""
    task_params: dict = field(default_factory=dict)
    ee_frame: str | None = None              # default robot.ee_frame
    suf_frame: str | None = None             # disturbance frame of NLP 3 (default: ee_frame)
    robust_formulation: str | None = None    # NLP 3: "vertices" (exact-robust) | "paper"; None: config/solver.yaml
    start: str = "fixed"                     # "fixed": knot 0 is q_start; "free": only the feet are at
                                             # their start footholds, the posture at rest is optimised
    suf_floor: np.ndarray | None = None      # (N,) [N] NLP 3: ρ_k >= floor_k (e.g. the baseline's SUF)
    exact_cuts: list = field(default_factory=list)   # NLP 3: (mesh point k, force (3,) [N, world] at suf_frame)
                                             # that the robot must resist at k with a response of its own
    exact_floor_rounds: int | None = None    # NLP 3 (exact-robust, floor): re-solves with exact cuts
                                             # (`planner.solve_robust`); None: config/solver.yaml
    optimize_footholds: bool = False         # Sec. 5: the xy of every stance phase's foothold is a
                                             # decision variable (flat ground), within foothold_box
    foothold_box: float = 0.15               # [m] max |Δx|, |Δy| from the given foothold
    fixed_joints: dict = field(default_factory=dict)   # joint index (0..17) -> angle [rad] at every knot
    ee_load: np.ndarray | None = None        # (N, 3) [N, world] a known force on the robot at ee_frame per
                                             # interval (a rope's tension, a held object's weight); None: none
    execution: dict = field(default_factory=dict)      # the task's ExecutionSpec (roloma_planner.execution)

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
    primal_dual: dict | None = None      # x, lam_x, lam_g of the solver and n_fric (friction rows, last): for a
                                         # warm start of the same problem with more exact cuts (`solve`)


class PlanningError(ValueError):
    """A task or problem that cannot be posed (e.g. an unreachable target); `str()` is the reason."""


# ---- kernels ----------------------------------------------------------------------------------------
CONE_EPS = (1e-2, 1e-3)      # [N], [N m] smoothing of the NLP 3 norms (friction cones, torques)


class Kernels:
    """Per-interval and per-knot SX kernels with exact derivatives, compiled to C (cached).

    Scaling: the NLP's torque and force variables are dimensionless, τ = τ_max ⊙ τ̃ and
    λ = λ_scale λ̃ (λ_scale = m g / 4, a foot's share of the weight), and the inverse-dynamics rows
    are divided by `id_row_scale` (m g for base forces, m g · 1 m for base moments, τ_max for joints),
    so every block of the KKT system is O(1).
    """

    def __init__(self, robot: RobotDescription, ee_frame: str, compile: bool = True):
        self.layout = Layout.of(robot)
        mg = robot.weight
        self.tau_scale = robot.tau_max.copy()
        self.lam_scale = mg / self.layout.n_feet
        self.id_row_scale = np.concatenate([[mg] * 3, [mg * 1.0] * 3, robot.tau_max])
        self.rho_scale = 100.0                      # [N] per unit of the scaled SUF variable
        self.cone_eps = CONE_EPS
        self._dynamics = SymbolicDynamics(robot)
        self._compile = compile
        self._robust: dict[str, tuple] = {}
        self.dyn, self.dyn_jac, self.dyn_hess = self._interval_kernels()
        self.knot, self.knot_jac, self.knot_hess = self._knot_kernels(ee_frame)
        if compile:
            # the constraint kernels carry their Jacobian so the NLP's own derivative graphs
            # (built by nlpsol at set-up) exist; the solver itself uses *_jac / *_hess
            for name in ("dyn", "knot"):
                setattr(self, name, compile_function(getattr(self, name), with_jacobian=True))
            for name in ("dyn_jac", "dyn_hess", "knot_jac", "knot_hess"):
                setattr(self, name, compile_function(getattr(self, name)))

    def _interval_kernels(self, load_frame: str | None = None) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, upper-triangular Hessian of μᵀg) of one interval: the scaled inverse-dynamics defect
        and the integration defect, inputs z = [x_k, v_k, τ̃_k, λ̃_k, x_{k+1}, v_{k+1}] and h [s]; with a
        `load_frame`, the parameter is [h, f (3)]: a known world force f [N] on the robot at that frame's origin
        enters the inverse dynamics like a contact force (τ_all − J_fᵀ f)."""
        L = self.layout
        z = ca.SX.sym("z", L.n_dyn_in)
        par = ca.SX.sym("p", 1 + (SPACE_DIM if load_frame else 0))
        h = par[0]
        o = np.cumsum([0, L.nx, L.nv, L.n_tau, L.n_lambda, L.nx, L.nv])
        xk, vk, tk, lk, xk1, vk1 = (z[o[i]:o[i + 1]] for i in range(6))
        tau = ca.DM(self.tau_scale) * tk
        if load_frame:
            dyn = self._dynamics.with_contacts(self._dynamics.contact_frames + (load_frame,))
            tau_all = dyn.rnea_expr(xk, vk, (vk1 - vk) / h, ca.vertcat(self.lam_scale * lk, par[1:]))
        else:
            tau_all = self._dynamics.rnea_expr(xk, vk, (vk1 - vk) / h, self.lam_scale * lk)
        id_res = (tau_all - ca.vertcat(ca.SX.zeros(L.n_base), tau)) / ca.DM(self.id_row_scale)
        g = ca.vertcat(id_res, mrp.integrate_xq(xk, vk1, h) - xk1)
        mu = ca.SX.sym("mu", L.n_dyn_rows)
        Hd = ca.triu(ca.hessian(ca.dot(mu, g), z)[0])
        name = "roloma_dyn" + ("_load_" + "".join(ch if ch.isalnum() else "_" for ch in load_frame) if load_frame
                               else "")
        return (ca.Function(name, [z, par], [g]), ca.Function(name + "_jac", [z, par], [ca.jacobian(g, z)]),
                ca.Function(name + "_hess", [z, par, mu], [Hd]))

    def loaded_dynamics(self, frame: str) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, hess) of the interval rows with a known force at `frame` (`_interval_kernels`; cached,
        compiled unless compilation is off): parameters [h [s], f (3) [N, world]]."""
        key = (frame, "load")
        if key not in self._robust:
            fg, fj, fh = self._interval_kernels(frame)
            if self._compile:
                fg, fj, fh = compile_function(fg, with_jacobian=True), compile_function(fj), compile_function(fh)
            self._robust[key] = (fg, fj, fh)
        return self._robust[key]

    def _knot_kernels(self, ee_frame: str) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, upper-triangular Hessian of νᵀg) of one knot: foot positions, EE position and the EE
        axis alignment (EE axis p[0:3] in the EE frame, dotted with the world direction p[3:6])."""
        L, dyn = self.layout, self._dynamics
        x = ca.SX.sym("x", L.nx)
        p = ca.SX.sym("p", L.n_knot_params)
        feet = [dyn.frame_placement_expr(x, f)[0] for f in dyn.contact_frames]
        pe, Re = dyn.frame_placement_expr(x, ee_frame)
        gk = ca.vertcat(*feet, pe, ca.dot(ca.mtimes(Re, p[0:3]), p[3:6]))
        nu = ca.SX.sym("nu", L.n_knot_rows)
        return (ca.Function("roloma_knot", [x, p], [gk]), ca.Function("roloma_knot_jac", [x, p], [ca.jacobian(gk, x)]),
                ca.Function("roloma_knot_hess", [x, p, nu], [ca.triu(ca.hessian(ca.dot(nu, gk), x)[0])]))

    def robust(self, frame: str, vertices: int = 0) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, hess) of the NLP 3 robustness rows for a disturbance at `frame` (cached): the paper's
        (`vertices` 0, `_robust_rows`) or the exact-robust vertex rows (`_vertex_rows`).

        Inputs z = [x_k, τ̃_k, λ̃_k, ρ̃_k, responses] with ρ = rho_scale ρ̃ and the responses lam_scale times the
        scaled entries (row-major, 12 x 3 for the paper's K̄_λ, 12 x vertices for the vertex responses),
        parameters p = the 4 x 5 x 3 friction pyramid rows.
        """
        key = (frame, int(vertices))
        if key in self._robust:
            return self._robust[key]
        L = self.layout
        z = ca.SX.sym("z", L.n_rob_in(vertices or SPACE_DIM))
        p = ca.SX.sym("p", L.n_rob_params)
        g = self._vertex_rows(frame, int(vertices), z, p) if vertices else self._robust_rows(frame, z, p)
        name = "roloma_rob_" + (f"v{int(vertices)}_" if vertices else "") + "".join(
            ch if ch.isalnum() else "_" for ch in frame)
        self._robust[key] = self._row_kernels(name, z, p, g)
        return self._robust[key]

    def _row_kernels(self, name: str, z: ca.SX, p: ca.SX, g: ca.SX) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, upper-triangular Hessian of μᵀg) of rows g(z, p), compiled unless compilation is off."""
        mu = ca.SX.sym("mu", g.numel())
        fg = ca.Function(name, [z, p], [g])
        fj = ca.Function(name + "_jac", [z, p], [ca.jacobian(g, z)])
        fh = ca.Function(name + "_hess", [z, p, mu], [ca.triu(ca.hessian(ca.dot(mu, g), z)[0])])
        if self._compile:
            fg = compile_function(fg, with_jacobian=True)
            fj = compile_function(fj)
            fh = compile_function(fh)
        return fg, fj, fh

    def cut(self, frame: str) -> tuple[ca.Function, ca.Function, ca.Function]:
        """(g, jac, hess) of one exact cut (cached): a given force f (world, at `frame`) resisted by its own response
        Δλ, rows as `_vertex_rows` for one vertex (base rows, every foot's pyramid rows, the torques) with r d_v
        replaced by f. Inputs z = [x_k, τ̃_k, λ̃_k, Δλ̃] (Δλ = lam_scale Δλ̃), p = [the 4 x 5 x 3 pyramid rows, f]."""
        key = (frame, "cut")
        if key in self._robust:
            return self._robust[key]
        L, dyn = self.layout, self._dynamics
        z = ca.SX.sym("z", L.n_cut_in)
        p = ca.SX.sym("p", L.n_rob_params + SPACE_DIM)
        o = np.cumsum([0, L.nx, L.n_tau, L.n_lambda, L.n_lambda])
        x, tk, lk, dk = (z[o[i]:o[i + 1]] for i in range(4))
        tau, lam, dlam = ca.DM(self.tau_scale) * tk, self.lam_scale * lk, self.lam_scale * dk
        Js = ca.vertcat(*[dyn.frame_jacobian_expr(x, f)[0:3, :] for f in dyn.contact_frames])
        Je = dyn.frame_jacobian_expr(x, frame)[0:3, :]
        G = ca.mtimes(Js.T, dlam) + ca.mtimes(Je.T, p[L.n_rob_params:])
        A = ca.reshape(p[:L.n_rob_params], SPACE_DIM, L.n_feet * PYRAMID_ROWS).T
        rows = self._response_rows(A, tau, lam, dlam, G)
        name = "roloma_cut_" + "".join(ch if ch.isalnum() else "_" for ch in frame)
        self._robust[key] = self._row_kernels(name, z, p, ca.vertcat(*rows))
        return self._robust[key]

    def _response_rows(self, A: ca.SX, tau: ca.SX, lam: ca.SX, dlam: ca.SX, G: ca.SX) -> list:
        """The rows of one response Δλ (`dlam`, 12) to one force, G = J_sᵀ Δλ + J_eᵀ f (nv): the base rows / (m g),
        every foot's pyramid rows A_f (λ_f + Δλ_f) / (m g) (A: 20 x 3), the torques (τ − G_limbs) / τ_max;
        `Layout.n_vertex_rows` rows in that order."""
        L = self.layout
        mg = self.id_row_scale[0]
        rows = [G[0:L.n_base] / mg]
        for f in range(L.n_feet):
            Af = A[PYRAMID_ROWS * f:PYRAMID_ROWS * (f + 1), :]
            rows.append(ca.mtimes(Af, lam[3 * f:3 * f + 3] + dlam[3 * f:3 * f + 3]) / mg)
        rows.append((tau - G[L.n_base:]) / ca.DM(self.tau_scale))
        return rows

    def _vertex_rows(self, frame: str, vertices: int, z: ca.SX, p: ca.SX) -> ca.SX:
        """The exact-robust rows (`directions`): for every vertex d_v of the inscribed polytope its own response
        Δλ_v resists the force r d_v (world, at `frame`), with v̇ kept:
            base rows   (J_s^baseᵀ Δλ_v + J_e^baseᵀ r d_v) / (m g) = 0                          (n_base)
            friction    a_iᵀ (λ_f + Δλ_v,f) / (m g) <= 0   for every pyramid row of every foot   (20)
            torques     (τ − (J_s^limbsᵀ Δλ_v + J_e^limbsᵀ r d_v)) / τ_max in [−1, 1]            (n_tau)
        Linear in the responses and r. Rows vertex-major (`Layout.n_vertex_rows` each), then 2 n_tau ball rows
            (±τ_j + r sqrt(‖J_e[:, j]‖² + ε²)) / τ_max <= 1
        which the transcription uses instead of the vertex torque rows for the joints no foot moves (the arm: their
        Δτ = −J_eᵀ f depends on the force alone, so the whole ball of radius r is asked exactly, as tight a proxy of
        the exact SUF as the vertices are elsewhere; ε = cone_eps[1] N m, conservative).
        """

        from roloma_planner.nlp.directions import sphere_vertices

        L, dyn = self.layout, self._dynamics
        o = np.cumsum([0, L.nx, L.n_tau, L.n_lambda, 1, L.n_gain(vertices)])
        x, tk, lk, rk, kk = (z[o[i]:o[i + 1]] for i in range(5))
        tau = ca.DM(self.tau_scale) * tk
        lam = self.lam_scale * lk
        r = self.rho_scale * rk
        Lam = self.lam_scale * ca.reshape(kk, vertices, L.n_lambda).T                           # (12, V)
        Js = ca.vertcat(*[dyn.frame_jacobian_expr(x, f)[0:3, :] for f in dyn.contact_frames])   # (12, nv)
        Je = dyn.frame_jacobian_expr(x, frame)[0:3, :]                                          # (3, nv)
        G = ca.mtimes(Js.T, Lam) + ca.mtimes(Je.T, ca.DM(sphere_vertices(vertices).T)) * r       # (nv, V)
        A = ca.reshape(p, SPACE_DIM, L.n_feet * PYRAMID_ROWS).T                                 # (20, 3)
        rows = []
        for v in range(vertices):
            rows += self._response_rows(A, tau, lam, Lam[:, v], G[:, v])
        nrm = ca.sqrt(ca.sum1(Je[:, L.n_base:] ** 2).T + self.cone_eps[1] ** 2) * r
        rows += [(nrm + tau) / ca.DM(self.tau_scale), (nrm - tau) / ca.DM(self.tau_scale)]
        return ca.vertcat(*rows)

    def _robust_rows(self, frame: str, z: ca.SX, p: ca.SX) -> ca.SX:
        """The paper's scaled rows: eq. 18 / (m g) (18), eq. 16 / (m g) (20, feet in order, faces as
        `friction_pyramid`), eq. 19 / τ_max (36: +τ then −τ), with z, p as `robust`.
        The norms are smoothed as sqrt(‖x‖² + ε²), which is differentiable everywhere, keeps a non-zero
        gradient in the slack at x = 0 (a squared form would be degenerate where a force touches a
        pyramid face) and is conservative: it tightens each cone by at most ε (`cone_eps`, N and N m).
        """
        L, dyn = self.layout, self._dynamics
        mg = self.id_row_scale[0]
        o = np.cumsum([0, L.nx, L.n_tau, L.n_lambda, 1, L.n_gain()])
        x, tk, lk, rk, kk = (z[o[i]:o[i + 1]] for i in range(5))
        tau = ca.DM(self.tau_scale) * tk
        lam = self.lam_scale * lk
        rho = self.rho_scale * rk
        K = self.lam_scale * ca.reshape(kk, SPACE_DIM, L.n_lambda).T                   # (12, 3)
        Js = ca.vertcat(*[dyn.frame_jacobian_expr(x, f)[0:3, :] for f in dyn.contact_frames])   # (12, nv)
        Je = dyn.frame_jacobian_expr(x, frame)[0:3, :]                                            # (3, nv)
        G = ca.mtimes(Js.T, K) + Je.T * rho                                                       # (nv, 3)
        rows = [ca.reshape(G[0:L.n_base, :].T, L.n_balance_rows, 1) / mg]
        eps_f, eps_t = self.cone_eps
        for f in range(L.n_feet):
            Kf = K[3 * f:3 * f + 3, :]
            for i in range(PYRAMID_ROWS):
                a0 = SPACE_DIM * (PYRAMID_ROWS * f + i)
                a = p[a0:a0 + 3]
                xi = ca.mtimes(Kf.T, a)
                si = -ca.dot(a, lam[3 * f:3 * f + 3])            # slack of the nominal force, >= 0
                rows.append((ca.sqrt(ca.dot(xi, xi) + eps_f ** 2) - si) / mg)
        Ktau = -G[L.n_base:, :]
        tmax = ca.DM(self.tau_scale)
        nrm = ca.sqrt(ca.sum2(Ktau ** 2) + eps_t ** 2)
        rows.append((nrm - (tmax - tau)) / tmax)
        rows.append((nrm - (tmax + tau)) / tmax)
        return ca.vertcat(*rows)


@lru_cache(maxsize=4)
def kernels_for(robot: RobotDescription, ee_frame: str, compile: bool = True) -> Kernels:
    return Kernels(robot, ee_frame, compile)


def _sp_triplets(sp: ca.Sparsity) -> tuple[np.ndarray, np.ndarray]:
    r, c = sp.get_triplet()
    return np.asarray(r, dtype=np.int64), np.asarray(c, dtype=np.int64)


@dataclass
class KernelBlock:
    """Constraint rows produced by one kernel mapped over instances (intervals or knots).

    zidx (n, nin): variable index of each kernel input per instance; params (n, np): constant inputs;
    rows (m, 2): selected (instance, kernel row) pairs in NLP row order, or None for all rows
    (instance-major); lo / hi: their bounds.
    """

    name: str
    fun: ca.Function
    jac: ca.Function
    hess: ca.Function
    zidx: np.ndarray
    params: np.ndarray
    rows: np.ndarray | None
    lo: np.ndarray
    hi: np.ndarray
    linear: list = field(default_factory=list)    # (block row, variable, coefficient) added to the rows

    def flat_rows(self, nout: int) -> np.ndarray:
        if self.rows is None:
            return np.arange(self.zidx.shape[0] * nout)
        return self.rows[:, 0] * nout + self.rows[:, 1]

    @property
    def n_rows(self) -> int:
        return self.lo.size


# ---- the transcription --------------------------------------------------------------------------------
@dataclass
class _KnotRows:
    """Knot-kernel rows being collected: (knot, kernel row) with bounds, and linear terms
    (row in this list, variable, coefficient) added to a row (e.g. a foothold variable)."""

    rows: list = field(default_factory=list)
    lo: list = field(default_factory=list)
    hi: list = field(default_factory=list)
    lin: list = field(default_factory=list)

    def add(self, knot: int, row: int, lo: float, hi: float) -> None:
        self.rows.append((knot, row))
        self.lo.append(lo)
        self.hi.append(hi)


@dataclass
class _Assembly:
    """The NLP's constraint expressions and the triplets (row, column, value) of its Jacobian and of the
    upper triangle of its Lagrangian Hessian, gathered block by block."""

    g: list = field(default_factory=list)
    j_rows: list = field(default_factory=list)
    j_cols: list = field(default_factory=list)
    j_vals: list = field(default_factory=list)
    h_rows: list = field(default_factory=list)
    h_cols: list = field(default_factory=list)
    h_vals: list = field(default_factory=list)

    def add_jacobian(self, rows, cols, vals) -> None:
        self.j_rows.append(rows)
        self.j_cols.append(cols)
        self.j_vals.append(vals)


class Transcription:
    """Builds NLP 1 for a `Problem`: index maps, bounds, initial guess, solver.

    `n_decision` is the number of decision variables ξ (all stages, plus the foothold variables);
    `ng` (after `build`) the number of constraint rows.
    """

    def __init__(self, problem: Problem, kernels: Kernels | None = None):
        self.pb = problem
        rb = problem.robot
        self.robot = rb
        self.layout = Layout.of(rb)
        self.N = N = problem.n_intervals
        if N < 2:
            raise PlanningError("need at least two intervals (duration * rate_hz >= 2)")
        self.M = N + 1
        self.h = problem.h
        self.ee_frame = problem.ee_frame or rb.ee_frame
        self.kernels = kernels or kernels_for(rb, self.ee_frame)
        sched = problem.schedule
        if sched.n_intervals != N or sched.n_feet != self.layout.n_feet:
            raise PlanningError(f"contact schedule has {sched.n_intervals} intervals / {sched.n_feet} feet, "
                                f"problem has {N} / {self.layout.n_feet}")
        sched.validate()
        self.stance = sched.stance()
        self.interval_phase = sched.interval_phase()     # (N, n_feet) stance phase per interval, or -1
        self.ee_load = None
        if problem.ee_load is not None:
            self.ee_load = np.asarray(problem.ee_load, dtype=float)
            if self.ee_load.shape != (N, SPACE_DIM) or not np.all(np.isfinite(self.ee_load)):
                raise PlanningError(f"ee_load must be {N} x 3 finite forces [N] (one per interval)")
        self.robust = problem.objective == "robust"
        self.suf_frame = problem.suf_frame or self.ee_frame
        self.robust_formulation, self.vertices = robust_formulation(problem.robust_formulation)
        self.robust_cols = self.vertices or SPACE_DIM      # columns of the response matrix (see Layout)
        if self.robust:
            self.robot.frame_id(self.suf_frame)          # ValueError for an unknown frame
        self._index()
        self._bounds()
        self._knot_rows()
        self._friction_rows()

    # -- variable layout (eq. 4) --
    def _index(self) -> None:
        N, L = self.N, self.layout
        stage = L.n_stage + (L.n_robust(self.robust_cols) if self.robust else 0)
        self.n_decision = stage * N + L.nx + L.nv
        n_ph = len(self.pb.schedule.phases)
        self.ifoot = (self.n_decision + np.arange(2 * n_ph).reshape(n_ph, 2)) if self.pb.optimize_footholds \
            else np.zeros((0, 2), dtype=np.int64)
        self.n_decision += self.ifoot.size
        base = np.arange(self.M) * stage
        self.ix = base[:, None] + np.arange(L.nx)                               # (M, nx)
        self.iv = base[:, None] + L.nx + np.arange(L.nv)                        # (M, nv)
        self.itau = base[:N, None] + L.nx + L.nv + np.arange(L.n_tau)           # (N, n_tau)
        self.ilam = base[:N, None] + L.nx + L.nv + L.n_tau + np.arange(L.n_lambda)   # (N, n_lambda)
        self.zdyn = np.hstack([self.ix[:N], self.iv[:N], self.itau, self.ilam,
                               self.ix[1:], self.iv[1:]])                       # (N, n_dyn_in)
        if self.robust:
            o = L.n_stage
            self.irho = base[:N] + o                                            # (N,)
            self.iK = base[:N, None] + o + 1 + np.arange(L.n_gain(self.robust_cols))   # (N, n_gain)
            self.zrob = np.hstack([self.ix[:N], self.itau, self.ilam, self.irho[:, None], self.iK])
        cuts = self.pb.exact_cuts if self.robust else []
        # a cut at mesh point k uses x_k and the torques and forces of interval min(k, N - 1), as the SUF profiles
        self.cut_k = np.array([int(k) for k, _ in cuts], dtype=np.int64)
        if np.any((self.cut_k < 0) | (self.cut_k > N)):
            raise PlanningError(f"exact cuts must be at mesh points 0..{N}")
        self.cut_i = np.minimum(self.cut_k, N - 1)
        self.icut = self.n_decision + np.arange(len(cuts) * L.n_lambda).reshape(len(cuts), L.n_lambda)
        self.n_decision += self.icut.size
        self.zcut = np.hstack([self.ix[self.cut_k], self.itau[self.cut_i], self.ilam[self.cut_i], self.icut]) \
            if len(cuts) else np.zeros((0, L.n_cut_in), dtype=np.int64)

    def _bounds(self) -> None:
        rb, pb, N, nb = self.robot, self.pb, self.N, self.layout.n_base
        lb = np.full(self.n_decision, -np.inf)
        ub = np.full(self.n_decision, np.inf)
        x0 = mrp.pin_q_to_xq(pb.q_start)
        # base position: generous box; MRP: |σ_i| <= 1.5 keeps away from the 360° singularity
        ground = float(np.mean([p.foothold[2] for p in pb.schedule.phases])) if pb.schedule.phases else 0.0
        zmin, zmax = rb.config["planning"]["base_height"]
        lo_x = np.concatenate([x0[:2] - 2.0, [ground + zmin], -1.5 * np.ones(3), rb.q_lower])
        hi_x = np.concatenate([x0[:2] + 2.0, [ground + zmax], 1.5 * np.ones(3), rb.q_upper])
        lb[self.ix] = lo_x
        ub[self.ix] = hi_x
        vmax = np.concatenate([[2.0, 2.0, 2.0, 3.0, 3.0, 3.0], rb.v_max])
        lb[self.iv], ub[self.iv] = -vmax, vmax
        lb[self.itau], ub[self.itau] = -1.0, 1.0            # τ̃ = τ / τ_max
        # swing feet carry no force
        lam_free = np.repeat(self.stance, SPACE_DIM, axis=1)
        lb[self.ilam] = np.where(lam_free, -np.inf, 0.0)
        ub[self.ilam] = np.where(lam_free, np.inf, 0.0)
        if self.robust:
            lb[self.irho], ub[self.irho] = 0.0, np.inf
            k_free = np.repeat(self.stance, SPACE_DIM * self.robust_cols, axis=1)   # swing feet's rows are zero
            lb[self.iK] = np.where(k_free, -np.inf, 0.0)
            ub[self.iK] = np.where(k_free, np.inf, 0.0)
            c_free = lam_free[self.cut_i]
            lb[self.icut] = np.where(c_free, -np.inf, 0.0)
            ub[self.icut] = np.where(c_free, np.inf, 0.0)
        box = pb.foothold_box
        for i, ph in enumerate(pb.schedule.phases if pb.optimize_footholds else []):
            lb[self.ifoot[i]] = ph.foothold[:2] - box
            ub[self.ifoot[i]] = ph.foothold[:2] + box
        for j, angle in pb.fixed_joints.items():
            lb[self.ix[:, nb + int(j)]] = ub[self.ix[:, nb + int(j)]] = float(angle)
        if self.robust and pb.suf_floor is not None:
            floor = np.asarray(pb.suf_floor, dtype=float).reshape(-1)[:N]
            lb[self.irho] = np.maximum(floor, 0.0) / self.kernels.rho_scale
        # start state and rest at both ends
        if pb.start not in ("fixed", "free"):
            raise PlanningError(f"start must be 'fixed' or 'free', not '{pb.start}'")
        if pb.start == "fixed":
            lb[self.ix[0]] = ub[self.ix[0]] = x0
        lb[self.iv[0]] = ub[self.iv[0]] = 0.0
        lb[self.iv[N]] = ub[self.iv[N]] = 0.0
        if np.any(x0[nb:] < rb.q_lower - 1e-9) or np.any(x0[nb:] > rb.q_upper + 1e-9):
            raise PlanningError("start configuration violates the joint limits")
        self.lbx, self.ubx, self.x_start = lb, ub, x0

    # -- knot constraints: stance feet, swing clearance, end-effector targets --
    def _knot_rows(self) -> None:
        """The selected knot-kernel rows with their bounds, in (knot, row) order (`knot_rows`, `knot_lo`,
        `knot_hi`, `knot_lin`) and the kernel parameters per knot (`knot_params`)."""
        knot_phase = self.pb.schedule.knot_phase()                   # (M, n_feet)
        acc = _KnotRows()
        params = np.zeros((self.M, self.layout.n_knot_params))
        k_first = 1 if self.pb.start == "fixed" else 0      # a fixed knot 0 has constant constraints
        for k in range(k_first, self.M):
            for f in range(self.layout.n_feet):
                if knot_phase[k, f] >= 0:
                    self._stance_foot_rows(acc, knot_phase, k, f)
                else:
                    self._swing_foot_row(acc, knot_phase, k, f)
        self._ee_target_rows(acc, params)
        order = np.lexsort(([r for _, r in acc.rows], [k for k, _ in acc.rows])) if acc.rows \
            else np.array([], int)
        inv = np.empty_like(order)
        inv[order] = np.arange(order.size)
        self.knot_lin = [(int(inv[r]), v, c) for r, v, c in acc.lin]     # rows renumbered after sorting
        self.knot_rows = np.array(acc.rows, dtype=np.int64).reshape(-1, 2)[order]
        self.knot_lo = np.array(acc.lo)[order] if acc.rows else np.zeros(0)
        self.knot_hi = np.array(acc.hi)[order] if acc.rows else np.zeros(0)
        self.knot_params = params

    def _stance_foot_rows(self, acc: _KnotRows, knot_phase: np.ndarray, k: int, f: int) -> None:
        """Foot f at knot k is at the foothold of its stance phase (a variable in x, y when the footholds
        are optimised)."""
        phase = knot_phase[k, f]
        # v_N = 0 makes x_N = x_{N-1}: the rows at N would duplicate those at N-1
        if k == self.N and knot_phase[self.N - 1, f] == phase:
            return
        fh = self.pb.schedule.phases[phase].foothold
        for a in range(3):
            if self.pb.optimize_footholds and a < 2:
                # FK_a(x_k) − p_a = 0 with the foothold p a decision variable
                acc.lin.append((len(acc.rows), int(self.ifoot[phase, a]), -1.0))
                acc.add(k, SPACE_DIM * f + a, 0.0, 0.0)
            else:
                acc.add(k, SPACE_DIM * f + a, fh[a], fh[a])

    def _swing_foot_row(self, acc: _KnotRows, knot_phase: np.ndarray, k: int, f: int) -> None:
        """Swing foot f at knot k: above the ground it left, by the clearance in the middle of the swing."""
        pb = self.pb
        s0, s1 = self._swing_span(knot_phase[:, f], k)
        frac = (k - s0) / max(1, s1 - s0)
        ground = self._ground_below(f, s0)
        clear = pb.swing_clearance if 0.3 <= frac <= 0.7 else 0.0
        acc.add(k, SPACE_DIM * f + 2, ground + clear, ground + pb.swing_max_height)

    def _ee_target_rows(self, acc: _KnotRows, params: np.ndarray) -> None:
        """End-effector position boxes and axis alignments of the problem's targets."""
        pb, N = self.pb, self.N
        seen_pos, seen_axis = {}, set()
        for t in pb.ee_targets:
            if not 0 <= t.knot <= N:
                raise PlanningError(f"end-effector target at knot {t.knot} outside 0..{N}")
            if t.knot == 0 and pb.start == "fixed":
                continue   # checked against the start state by the task
            if t.position is not None and not self._ee_position_rows(acc, t, seen_pos):
                continue   # the target repeats the one at N − 1 (the robot is at rest at the end)
            if t.axis is not None and not (t.knot == N and N - 1 in seen_axis):
                seen_axis.add(t.knot)
                self._ee_axis_row(acc, t, params)

    def _ee_position_rows(self, acc: _KnotRows, t: EndEffectorTarget, seen_pos: dict) -> bool:
        """EE origin within t.pos_tol of t.position at t.knot. False (no rows) for a target at N when
        N − 1 has one: x_N = x_{N-1}, so it must be the same target."""
        N, k = self.N, t.knot
        p = np.asarray(t.position, dtype=float)
        if k == N and N - 1 in seen_pos:
            if np.max(np.abs(seen_pos[N - 1] - p)) > t.pos_tol + 1e-12:
                raise PlanningError("end-effector targets at the last two knots differ, but the robot "
                                    "is at rest at the end (v_N = 0): hold the final target")
            return False
        seen_pos[k] = p
        for a in range(3):
            acc.add(k, self.layout.n_knot_ee_row + a, p[a] - t.pos_tol, p[a] + t.pos_tol)
        return True

    def _ee_axis_row(self, acc: _KnotRows, t: EndEffectorTarget, params: np.ndarray) -> None:
        """EE axis aligned with (or perpendicular to) t.direction within t.angle_tol at t.knot."""
        d = np.asarray(t.direction, dtype=float)
        a = np.asarray(t.axis, dtype=float)
        params[t.knot] = np.concatenate([a / np.linalg.norm(a), d / np.linalg.norm(d)])
        row = self.layout.n_knot_ee_row + 3
        if t.mode == "perpendicular":
            acc.add(t.knot, row, -math.sin(t.angle_tol), math.sin(t.angle_tol))
        else:
            acc.add(t.knot, row, math.cos(t.angle_tol), np.inf)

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
        knot_phase = self.pb.schedule.knot_phase()
        ph = knot_phase[max(knot, 0), foot]
        if ph < 0:
            ph = max(p for p in knot_phase[:, foot])
        return float(self.pb.schedule.phases[ph].foothold[2])

    # -- friction pyramids (linear in λ) --
    def _friction_rows(self) -> None:
        sched = self.pb.schedule
        ip = self.interval_phase
        r, c, val = [], [], []
        n = 0
        for k in range(self.N):
            for f in range(self.layout.n_feet):
                ph = ip[k, f]
                if ph < 0:
                    continue
                A = friction_pyramid(sched.phases[ph].normal, sched.phases[ph].mu)
                for i in range(PYRAMID_ROWS):
                    for a in range(SPACE_DIM):
                        r.append(n + i)
                        c.append(self.ilam[k, SPACE_DIM * f + a])
                        val.append(A[i, a])
                n += PYRAMID_ROWS
        self.n_fric = n
        self.fric = (np.array(r, dtype=np.int64), np.array(c, dtype=np.int64), np.array(val))

    # -- constraint blocks --------------------------------------------------------------------------
    def blocks(self) -> list["KernelBlock"]:
        """The NLP's constraint rows as kernel blocks, in row order (linear friction rows come last)."""
        K, N, n_rows = self.kernels, self.N, self.layout.n_dyn_rows
        if self.pb.ee_load is None:
            dyn, dyn_params = (K.dyn, K.dyn_jac, K.dyn_hess), np.full((N, 1), self.h)
        else:
            dyn = K.loaded_dynamics(self.ee_frame)
            dyn_params = np.column_stack([np.full(N, self.h), self.ee_load])
        out = [KernelBlock("dynamics", *dyn, self.zdyn, dyn_params, None, np.zeros(N * n_rows), np.zeros(N * n_rows)),
               KernelBlock("kinematics", K.knot, K.knot_jac, K.knot_hess, self.ix, self.knot_params,
                           self.knot_rows, self.knot_lo, self.knot_hi, self.knot_lin)]
        if self.robust:
            out.append(self._robust_block())
        if self.cut_k.size:
            out.append(self._cut_block())
        return out

    def _cut_block(self) -> "KernelBlock":
        """The exact cuts' rows: per cut one response's rows (`_response_selection`) with every joint's torque."""
        fg, fj, fh = self.kernels.cut(self.suf_frame)
        L = self.layout
        params = np.zeros((self.cut_k.size, L.n_rob_params + SPACE_DIM))
        rows, lo, hi = [], [], []
        for c, (_, force) in enumerate(self.pb.exact_cuts):
            k = int(self.cut_i[c])
            stance = self._pyramid_params(k, params[c])
            params[c, L.n_rob_params:] = np.asarray(force, dtype=float)
            self._response_selection(c, 0, k, stance, range(L.n_tau), rows, lo, hi)
        return KernelBlock("exact cuts", fg, fj, fh, self.zcut, params, np.array(rows, dtype=np.int64),
                           np.array(lo), np.array(hi))

    def _robust_block(self) -> "KernelBlock":
        fg, fj, fh = self.kernels.robust(self.suf_frame, self.vertices)
        L = self.layout
        n_bal = L.n_balance_rows
        params = np.zeros((self.N, L.n_rob_params))
        rows, lo, hi = [], [], []
        for k in range(self.N):
            stance = self._pyramid_params(k, params[k])
            if self.vertices:
                self._vertex_selection(k, stance, rows, lo, hi)
                continue
            rows += [(k, r) for r in range(n_bal)]
            rows += [(k, n_bal + PYRAMID_ROWS * f + i) for f in stance for i in range(PYRAMID_ROWS)]
            rows += [(k, n_bal + PYRAMID_ROWS * L.n_feet + j) for j in range(2 * L.n_tau)]
            n_new = n_bal + PYRAMID_ROWS * len(stance) + 2 * L.n_tau
            lo += [0.0] * n_bal + [-np.inf] * (n_new - n_bal)
            hi += [0.0] * n_new
        return KernelBlock("robustness", fg, fj, fh, self.zrob, params, np.array(rows, dtype=np.int64),
                           np.array(lo), np.array(hi))

    def _pyramid_params(self, k: int, out: np.ndarray) -> list[int]:
        """Write interval k's friction-pyramid rows of every stance foot (5 x 3 each, foot-major) into the first
        `Layout.n_rob_params` entries of `out` (swing feet stay zero); returns the stance feet."""
        sched = self.pb.schedule
        n = PYRAMID_ROWS * SPACE_DIM
        stance = []
        for f in range(self.layout.n_feet):
            ph = self.interval_phase[k, f]
            if ph >= 0:
                out[n * f:n * (f + 1)] = friction_pyramid(sched.phases[ph].normal, sched.phases[ph].mu).ravel()
                stance.append(f)
        return stance

    def _vertex_selection(self, k: int, stance: list[int], rows: list, lo: list, hi: list) -> None:
        """The vertex kernel's rows used at interval k: per vertex one response's rows (`_response_selection`) with
        the torques of the leg joints; once, the ball rows of the arm joints (<= 1)."""
        L = self.layout
        nr = L.n_vertex_rows
        legs = [j for leg in self.robot.legs for j in self.robot.leg_joint_indices(leg)]
        arm = [j for j in range(L.n_tau) if j not in legs]
        for v in range(self.vertices):
            self._response_selection(k, v * nr, k, stance, legs, rows, lo, hi)
        ball0 = self.vertices * nr
        rows += [(k, ball0 + s * L.n_tau + j) for s in range(2) for j in arm]
        lo += [-np.inf] * (2 * len(arm))
        hi += [1.0] * (2 * len(arm))

    def _response_selection(self, inst: int, r0: int, k: int, stance: list[int], joints, rows: list, lo: list,
                            hi: list) -> None:
        """The rows of one response (`Kernels._response_rows`, from kernel row r0 of instance `inst`) used at interval
        k: the base rows (= 0), the stance feet's pyramid faces (<= 0; the normal row is implied by the four faces
        for μ > 0, see `robustness._build_group`) and the torques of `joints` (in [-1, 1])."""
        L = self.layout
        fr0, tr0 = r0 + L.n_base, r0 + L.n_base + L.n_feet * PYRAMID_ROWS
        faces = [i for i in range(PYRAMID_ROWS) if FACE_NAMES[i] != "normal" or not self._mu_positive(k)]
        joints = list(joints)
        rows += [(inst, r0 + r) for r in range(L.n_base)]
        lo += [0.0] * L.n_base
        hi += [0.0] * L.n_base
        rows += [(inst, fr0 + PYRAMID_ROWS * f + i) for f in stance for i in faces]
        lo += [-np.inf] * (len(faces) * len(stance))
        hi += [0.0] * (len(faces) * len(stance))
        rows += [(inst, tr0 + j) for j in joints]
        lo += [-1.0] * len(joints)
        hi += [1.0] * len(joints)

    def _mu_positive(self, k: int) -> bool:
        """Every stance phase of interval k has a positive friction coefficient."""
        return all(self.pb.schedule.phases[ph].mu > 0.0 for ph in self.interval_phase[k] if ph >= 0)

    def build(self):
        """Returns (nlp dict, jac_g Function, hess_lag Function) with exact, assembled derivatives."""
        X = ca.MX.sym("xi", self.n_decision)
        lam_f = ca.MX.sym("lam_f")
        blocks = self.blocks()
        fr, fc, fv = self.fric
        ng = sum(b.n_rows for b in blocks) + self.n_fric
        lam_g = ca.MX.sym("lam_g", ng)
        lam_full = ca.vertcat(lam_g, 0.0)            # index ng is a zero multiplier
        acc = _Assembly()
        row0 = 0
        for b in blocks:
            row0 += self._assemble_block(acc, b, X, lam_full, row0)
        A_fric = ca.DM.triplet(fr.tolist(), fc.tolist(), ca.DM(fv), self.n_fric, self.n_decision)
        g = ca.vertcat(*acc.g, ca.mtimes(A_fric, X))
        acc.add_jacobian(row0 + fr, fc, ca.DM(fv))

        # objective: quadratic regularisation (baseline) and, for NLP 3, −mean scaled SUF
        w, c = self.objective_weights()
        f = ca.dot(ca.DM(w) * X, X) + ca.dot(ca.DM(c), X)
        jac_g = self._jacobian_function(acc, X, g, ng)
        hess_lag = self._hessian_function(acc, X, lam_f, lam_g, w)
        self.ng = ng
        self._blocks = blocks
        return {"x": X, "f": f, "g": g}, jac_g, hess_lag

    def _assemble_block(self, acc: _Assembly, b: "KernelBlock", X: ca.MX, lam_full: ca.MX, row0: int) -> int:
        """Add block b (its rows start at NLP row `row0`) to `acc`: its constraint expressions, Jacobian
        nonzeros and Hessian upper triangles (weighted by its multipliers in `lam_full`). Returns its
        number of rows."""
        n, nin = b.zidx.shape
        Z = ca.reshape(X[b.zidx.ravel().tolist()], nin, n)
        P = ca.DM(b.params.T)
        nout = b.fun.size1_out(0)
        sel = b.flat_rows(nout)                  # selected rows, flat index k * nout + r
        G = ca.vec(b.fun.map(n)(Z, P))
        G = G[sel.tolist()] if b.rows is not None else G
        if b.linear:
            lr, lv, lc = (np.array(a) for a in zip(*b.linear))
            G = G + ca.mtimes(ca.DM.triplet(lr.tolist(), lv.tolist(), ca.DM(lc), sel.size, self.n_decision), X)
            acc.add_jacobian(row0 + lr, lv, ca.DM(lc))
        acc.g.append(G)
        acc.add_jacobian(*_block_jacobian(b, Z, P, sel, row0))
        # Hessian: kernel upper triangles with the block's multipliers (zero for unselected rows)
        mu_idx = np.full(n * nout, lam_full.numel() - 1, dtype=np.int64)     # the zero multiplier
        mu_idx[sel] = row0 + np.arange(sel.size)
        MU = ca.reshape(lam_full[mu_idx.tolist()], nout, n)
        hr, hc = _sp_triplets(b.hess.sparsity_out(0))
        acc.h_rows.append(b.zidx[:, hr].ravel())
        acc.h_cols.append(b.zidx[:, hc].ravel())
        acc.h_vals.append(_nonzeros(b.hess.map(n)(Z, P, MU)))
        return sel.size

    def _jacobian_function(self, acc: _Assembly, X: ca.MX, g: ca.MX, ng: int) -> ca.Function:
        """jac_g for nlpsol: (ξ, p) -> (g, ∂g/∂ξ), the Jacobian assembled from the gathered triplets."""
        all_r = np.concatenate(acc.j_rows)
        all_c = np.concatenate(acc.j_cols)
        Jsp, mapping = ca.Sparsity.triplet(ng, self.n_decision, all_r.tolist(), all_c.tolist(), True)
        mapping = np.asarray(mapping, dtype=np.int64)
        if Jsp.nnz() != all_r.size:
            raise RuntimeError("duplicate Jacobian entries in the transcription (bug)")
        perm = np.empty_like(mapping)
        perm[mapping] = np.arange(mapping.size)
        J = ca.MX(Jsp, ca.vertcat(*acc.j_vals)[perm.tolist()])
        self.jac_nnz = Jsp.nnz()
        return ca.Function("nlp_jac_g", [X, ca.MX.sym("p", 0)], [g, J], ["x", "p"], ["g", "jac_g_x"])

    def _hessian_function(self, acc: _Assembly, X: ca.MX, lam_f: ca.MX, lam_g: ca.MX,
                          w: np.ndarray) -> ca.Function:
        """hess_lag for nlpsol: the upper triangle of σ ∇²f + Σ λ_i ∇²g_i from the gathered triplets (entries
        at the same position are summed) and the diagonal objective weights w."""
        obj_idx = np.nonzero(w)[0]
        r_all = np.concatenate(acc.h_rows + [obj_idx])
        c_all = np.concatenate(acc.h_cols + [obj_idx])
        lo_, hi_ = np.minimum(r_all, c_all), np.maximum(r_all, c_all)
        Hsp, hmap = ca.Sparsity.triplet(self.n_decision, self.n_decision, lo_.tolist(), hi_.tolist(), True)
        hmap = np.asarray(hmap, dtype=np.int64)
        S = ca.DM(ca.Sparsity.triplet(Hsp.nnz(), r_all.size, hmap.tolist(), list(range(r_all.size))),
                  np.ones(r_all.size).tolist())
        hvals = ca.vertcat(*acc.h_vals, lam_f * ca.DM(2.0 * w[obj_idx]))
        H = ca.MX(Hsp, ca.mtimes(S, hvals))
        self.hess_nnz = Hsp.nnz()
        return ca.Function("nlp_hess_lag", [X, ca.MX.sym("p", 0), lam_f, lam_g], [H],
                           ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])

    def objective_weights(self) -> tuple[np.ndarray, np.ndarray]:
        """(w, c): the objective is Σ w_i ξ_i² + Σ c_i ξ_i over the scaled variables ξ."""
        w = np.zeros(self.n_decision)
        c = np.zeros(self.n_decision)
        cfg = load_solver_settings()
        h = self.h
        scale_lam = (self.kernels.lam_scale / self.robot.weight) ** 2
        if self.pb.objective == "baseline":
            wt = cfg.nlp1.weights
            w[self.itau] = wt.tau * h                          # |τ / τ_max|²
            w[self.ilam] = wt.lam * h * scale_lam              # |λ / (m g)|²
        elif self.pb.objective == "robust":
            wt = cfg.nlp3.weights
            c[self.irho] = -wt.rho / self.N                    # maximise the mean SUF (units of 100 N)
            w[self.itau] = wt.tau * h
            w[self.ilam] = wt.lam * h * scale_lam
        elif self.pb.objective != "none":
            raise PlanningError(f"objective must be 'baseline', 'none' or 'robust', not '{self.pb.objective}'")
        return w, c

    def bounds_g(self) -> tuple[np.ndarray, np.ndarray]:
        blocks = getattr(self, "_blocks", None) or self.blocks()
        lbg = np.concatenate([b.lo for b in blocks] + [np.full(self.n_fric, -np.inf)])
        ubg = np.concatenate([b.hi for b in blocks] + [np.zeros(self.n_fric)])
        return lbg, ubg

    # -- initial guess --
    def initial_guess(self, guess: Trajectory | None = None, suf_guess: tuple | None = None,
                      cut_guess=None) -> np.ndarray:
        """Static standing guess (start pose, gravity-compensating torques and forces) or a trajectory.

        NLP 3: `suf_guess` = (ρ (N,) [N], responses (N, 12, columns) [N]: the paper's K̄_λ, or the vertex
        responses) from an SUF analysis of `guess`; without it ρ = 0 and zero responses, which is feasible
        for the robustness rows of any feasible guess. `cut_guess`: (n_cuts, 12) [N] responses of the exact cuts
        (default zero).
        """
        K, L = self.kernels, self.layout
        z = np.zeros(self.n_decision)
        if self.robust and suf_guess is not None:
            rho, Kbar = suf_guess
            z[self.irho] = np.asarray(rho, dtype=float)[:self.N] / K.rho_scale
            z[self.iK] = np.asarray(Kbar, dtype=float)[:self.N].reshape(self.N, -1) / K.lam_scale
        if guess is not None and guess.n_intervals == self.N:
            for k in range(self.M):
                z[self.ix[k]] = mrp.pin_q_to_xq(guess.q[k])
                z[self.iv[k]] = guess.v[k]
            z[self.itau] = guess.tau / K.tau_scale
            z[self.ilam] = guess.lam.reshape(self.N, L.n_lambda) / K.lam_scale
        else:
            tau, lam = static_torques_forces(self.robot, self.pb.q_start, self.stance)
            z[self.ix] = self.x_start
            z[self.itau] = tau / K.tau_scale
            z[self.ilam] = lam.reshape(self.N, L.n_lambda) / K.lam_scale
        for i, ph in enumerate(self.pb.schedule.phases if self.pb.optimize_footholds else []):
            z[self.ifoot[i]] = ph.foothold[:2]
        if cut_guess is not None and self.cut_k.size:
            z[self.icut] = np.asarray(cut_guess, dtype=float).reshape(self.cut_k.size, -1) / K.lam_scale
        return np.clip(z, self.lbx, self.ubx)

    def _foothold(self, z: np.ndarray, phase: int) -> np.ndarray:
        fh = self.pb.schedule.phases[phase].foothold.copy()
        if self.pb.optimize_footholds:
            fh[:2] = z[self.ifoot[phase]]
        return fh

    # -- result --
    def unpack(self, z: np.ndarray, stats: dict) -> Trajectory:
        """The trajectory (physical units) and its meta data from the decision vector z."""
        pb, rb = self.pb, self.robot
        q = np.array([mrp.xq_to_pin_q(z[self.ix[k]]) for k in range(self.M)])
        v = z[self.iv]
        meta = {
            "task": pb.task, "task_params": pb.task_params, "rate_hz": pb.rate_hz, "duration": pb.duration,
            "objective": pb.objective, "mu": [p.mu for p in pb.schedule.phases][0] if pb.schedule.phases else None,
            "tau_max": rb.tau_max.tolist(), "armature": rb.armature.tolist(),
            "joint_names": list(rb.joint_names), "feet": list(rb.foot_frames), "legs": list(rb.legs),
            "ee_frame": self.ee_frame,
            "stance_phases": [{"foot": p.foot, "start": p.start, "end": p.end,
                               "foothold": self._foothold(z, i).tolist(), "given_foothold": p.foothold.tolist(),
                               "normal": p.normal.tolist(), "mu": p.mu} for i, p in enumerate(pb.schedule.phases)],
            "optimize_footholds": pb.optimize_footholds, "start": pb.start,
            "ee_targets": [{"knot": t.knot, "position": None if t.position is None else np.asarray(t.position).tolist(),
                            "pos_tol": t.pos_tol,
                            "axis": None if t.axis is None else np.asarray(t.axis).tolist(),
                            "direction": None if t.direction is None else np.asarray(t.direction).tolist(),
                            "angle_tol": t.angle_tol, "mode": t.mode} for t in pb.ee_targets],
            "solver": stats, "execution": dict(pb.execution),
        }
        if self.ee_load is not None:
            meta["ee_load_n"] = self.ee_load.tolist()
        t = np.arange(self.M) * self.h
        if self.robust:
            rho = z[self.irho] * self.kernels.rho_scale
            meta["nlp3"] = {"frame": self.suf_frame, "rho": rho.tolist(), "formulation": self.robust_formulation}
            if self.vertices:      # rho is the vertex radius r; the exact SUF is at least ratio * r
                from roloma_planner.nlp.directions import inscribed_ratio

                meta["nlp3"].update(vertices=self.vertices, inscribed_ratio=inscribed_ratio(self.vertices),
                                    certified_suf=(inscribed_ratio(self.vertices) * rho).tolist())
            if self.cut_k.size:
                meta["nlp3"]["exact_cuts"] = [{"k": int(k), "force": np.asarray(f, dtype=float).tolist()}
                                              for k, f in pb.exact_cuts]
                meta["nlp3"]["cut_responses"] = (z[self.icut] * self.kernels.lam_scale).tolist()
        tau = z[self.itau] * self.kernels.tau_scale
        lam = z[self.ilam].reshape(self.N, self.layout.n_feet, SPACE_DIM) * self.kernels.lam_scale
        return Trajectory(t, q, v, tau, lam, self.stance, meta)



def _nonzeros(m: ca.MX) -> ca.MX:
    """The structural nonzeros of a sparse MX as a dense column (column-major order)."""
    return m.nz[:]


def _block_jacobian(b: KernelBlock, Z: ca.MX, P: ca.DM, sel: np.ndarray, row0: int):
    """(rows, columns, values) of block b's Jacobian: the kernel nonzeros of the selected rows `sel`
    (flat index instance * n_out + kernel row), scattered to (NLP row from `row0`, variable)."""
    n, nout = b.zidx.shape[0], b.fun.size1_out(0)
    jr, jc = _sp_triplets(b.jac.sparsity_out(0))
    nnz = jr.size
    pos = np.full(n * nout, -1, dtype=np.int64)
    pos[sel] = np.arange(sel.size)
    inst = np.repeat(np.arange(n), nnz)
    kr = np.tile(jr, n)
    kc = np.tile(jc, n)
    grow = pos[inst * nout + kr]
    keep = grow >= 0
    return row0 + grow[keep], b.zidx[inst[keep], kc[keep]], _nonzeros(b.jac.map(n)(Z, P))[np.nonzero(keep)[0].tolist()]


# ---- solving ----------------------------------------------------------------------------------------------
class _Progress(ca.Callback):
    """IPOPT iteration callback: prints / forwards one line per iteration; a sink that returns True stops
    the solve (e.g. the planner's memory guard)."""

    def __init__(self, n_decision: int, ng: int, lbg, ubg, sink, every: int = 1):
        ca.Callback.__init__(self)
        self.n_decision, self.ng = n_decision, ng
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
            return ca.Sparsity.dense(self.n_decision)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        if n == "f":
            return ca.Sparsity.dense(1)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        g = np.asarray(arg[ca.nlpsol_out().index("g")]).ravel()
        f = float(arg[ca.nlpsol_out().index("f")])
        viol = float(np.max(np.concatenate([[0.0], self.lbg - g, g - self.ubg])))
        stop = False
        if self.sink is not None and self.it % self.every == 0:
            stop = bool(self.sink(self.it, f, viol, time.perf_counter() - self.t0))
        self.it += 1
        return [1 if stop else 0]          # non-zero: the sink asked to stop (IPOPT: User_Requested_Stop)


def print_progress(it: int, f: float, viol: float, elapsed: float) -> None:
    """Default progress sink: one line per iteration."""
    if it % 10 == 0:
        print(f"{'iter':>5} {'objective':>13} {'constr viol':>12} {'time [s]':>9}", flush=True)
    print(f"{it:5d} {f:13.6e} {viol:12.3e} {elapsed:9.2f}", flush=True)


def robust_formulation(name: str | None = None) -> tuple[str, int]:
    """(formulation, vertices) of NLP 3: `name` or config/solver.yaml's nlp3.formulation; vertices is 0 for the
    paper's. Raises PlanningError for an unknown name."""
    cfg = load_solver_settings().nlp3
    form = name or cfg.formulation
    if form not in ROBUST_FORMULATIONS:
        raise PlanningError(f"robust formulation must be one of {', '.join(ROBUST_FORMULATIONS)}, not '{form}'")
    return form, (int(cfg.vertices) if form == "vertices" else 0)


def solver_options(name: str = "ipopt", overrides: dict | None = None, section: str = "nlp1",
                   n_intervals: int | None = None) -> dict:
    """Solver options from config/solver.yaml (`<section>.<solver>`), with overrides.

    NLP 3 (with n_intervals): the configured `mu_init` is for a plan of `nlp3.mu_init_intervals` intervals
    and is scaled by mu_init_intervals / n_intervals, unless the overrides set it. NLP 3's objective is a
    mean over the mesh while IPOPT's barrier is a sum over it, so a fixed μ would weigh the barrier N times
    more at N intervals."""
    cfg = getattr(load_solver_settings(), section)
    opts = dict(getattr(cfg, name, None) or {})
    ref = getattr(cfg, "mu_init_intervals", None)
    if n_intervals and ref and "mu_init" in opts and "mu_init" not in (overrides or {}):
        opts["mu_init"] = float(opts["mu_init"]) * ref / n_intervals
    opts.update(overrides or {})
    return opts


def solve(problem: Problem, guess: Trajectory | None = None, solver: str | None = None,
          options: dict | None = None, progress=print_progress, kernels: Kernels | None = None,
          suf_guess: tuple | None = None, cut_guess=None, warm_start: SolveResult | None = None) -> SolveResult:
    """Solve NLP 1. `progress(it, f, viol, elapsed)` is called per iteration (None: silent).

    solver: the CasADi nlpsol plugin; only "ipopt" accepts the exact assembled derivatives (`jac_g`,
    `hess_lag`) this transcription provides (Fatrop and sqpmethod reject them; see
    bench/NLP1_SPEED_STUDY.md). Never raises for a solver failure: returns `success=False` with status and
    reason and the last iterate as `trajectory`. Raises PlanningError for a problem that cannot be posed.
    """
    t_build = time.perf_counter()
    tr = Transcription(problem, kernels)
    nlp, jac_g, hess_lag = tr.build()
    lbg, ubg = tr.bounds_g()
    section = "nlp3" if tr.robust else "nlp1"
    name = solver or getattr(load_solver_settings(), section).solver
    if name != "ipopt":
        raise PlanningError(f"solver '{name}' is not supported: roloma hands the NLP solver exact assembled "
                            "derivatives (jac_g, hess_lag), which only the CasADi 'ipopt' plugin accepts")
    plugin_opts = solver_options(name, options, section, tr.N if tr.robust else None)
    if warm_start is not None:
        plugin_opts = {**plugin_opts, **WARM_START_IPOPT}
    opts = {"jac_g": jac_g, "hess_lag": hess_lag, "print_time": False, "calc_lam_p": False,
            "ipopt": plugin_opts}
    if progress is not None:
        cb = _Progress(tr.n_decision, tr.ng, lbg, ubg, progress)
        opts["iteration_callback"] = cb
    S = ca.nlpsol(section, name, nlp, opts)
    build_s = time.perf_counter() - t_build
    z0 = tr.initial_guess(guess, suf_guess, cut_guess)
    warm = {}
    if warm_start is not None:
        z0, warm = _warm_point(warm_start.primal_dual, tr, z0)
    t0 = time.perf_counter()
    sol = S(x0=z0, lbx=tr.lbx, ubx=tr.ubx, lbg=lbg, ubg=ubg, **warm)
    wall = time.perf_counter() - t0
    st = S.stats()
    z = np.asarray(sol["x"]).ravel()
    status = str(st.get("return_status", "unknown"))
    success = bool(st.get("success", False))
    iters = int(st.get("iter_count", -1))
    stats = {"solver": name, "status": status, "success": success, "iterations": iters,
             "solve_s": wall, "build_s": build_s, "n_vars": tr.n_decision, "n_constraints": tr.ng,
             "jac_nnz": tr.jac_nnz, "hess_nnz": tr.hess_nnz, "objective": float(sol["f"]),
             "t_proc_nlp_f": st.get("t_proc_nlp_f"), "t_proc_nlp_jac_g": st.get("t_proc_nlp_jac_g"),
             "t_proc_nlp_hess_l": st.get("t_proc_nlp_hess_l"), "t_wall_total": st.get("t_wall_total")}
    traj = tr.unpack(z, stats)
    reason = "" if success else f"solver did not converge: {status} after {iters} iterations"
    pd = {"x": z, "lam_x": np.asarray(sol["lam_x"]).ravel(), "lam_g": np.asarray(sol["lam_g"]).ravel(),
          "n_fric": tr.n_fric}
    return SolveResult(success, status, reason, traj, iters, wall, stats, pd)


# IPOPT from a primal-dual point near the optimum (a re-solve with a few more rows): start with a small barrier
# parameter and keep the point where it is
WARM_START_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-8, "warm_start_bound_push": 1e-8,
                    "warm_start_slack_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8}


def _warm_point(prev: dict, tr: "Transcription", z0: np.ndarray) -> tuple[np.ndarray, dict]:
    """(x0, {lam_x0, lam_g0}) from the previous solve of the same problem with fewer exact cuts: its variables
    and multipliers where they still are (the new cuts' responses are appended to the variables, their rows
    inserted before the linear friction rows), `z0`'s values and zero multipliers for what is new."""
    nx_old, ng_old = prev["x"].size, prev["lam_g"].size
    if nx_old > z0.size or ng_old > tr.ng or prev["n_fric"] != tr.n_fric:
        raise ValueError("warm start from a different problem")
    x0 = z0.copy()
    x0[:nx_old] = prev["x"]
    lam_x = np.zeros(z0.size)
    lam_x[:nx_old] = prev["lam_x"]
    head = ng_old - prev["n_fric"]
    lam_g = np.concatenate([prev["lam_g"][:head], np.zeros(tr.ng - ng_old), prev["lam_g"][head:]])
    return np.clip(x0, tr.lbx, tr.ubx), {"lam_x0": lam_x, "lam_g0": lam_g}
