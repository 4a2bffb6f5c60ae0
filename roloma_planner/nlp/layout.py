"""Sizes of the transcription's variables and kernels, derived once from the robot.

Every size the NLP code needs comes from a `Layout` built with `Layout.of(robot)`; nothing else in
`roloma_planner.nlp` writes a literal size. All sizes are counts of scalar entries (dimensionless);
the units given are those of the entries. For the ANYmal B with the Kinova arm and point feet:
nx = nv = 24, n_tau = 18, n_feet = 4, n_base = 6, so n_lambda = 12, n_dyn_in = 126, n_dyn_rows = 48,
n_knot_rows = 16, n_gain() = 36, n_rob_in() = 91, n_rob_params = 60, n_rob_rows = 74, n_vertex_rows = 44.
"""
from __future__ import annotations

from dataclasses import dataclass

from roloma_planner.model.contacts import PYRAMID_ROWS
from roloma_planner.model.robot import RobotDescription

SPACE_DIM = 3          # components of a position, a force or a direction (x, y, z)


@dataclass(frozen=True)
class Layout:
    """Sizes of one robot's NLP (see the module docstring for the values of this robot)."""

    nx: int        # planner configuration x_q per knot: base position [m] (3), MRP σ (3), joints [rad] (nq − 1)
    nv: int        # velocity per knot: base linear / angular velocity in the base frame [m/s, rad/s], joint rates
    n_tau: int     # joint torques per interval [N m] (the actuated joints)
    n_feet: int    # point contacts, each with a world-frame force [N] on every interval
    n_base: int    # entries of the floating base (6): the first n_base of v and of the dynamics rows, and
                   # of x_q (position and MRP), so joint j is x_q[n_base + j] and v[n_base + j]

    @classmethod
    def of(cls, robot: RobotDescription) -> "Layout":
        return cls(nx=robot.nq - 1, nv=robot.nv, n_tau=robot.nj, n_feet=len(robot.foot_frames),
                   n_base=robot.n_base)

    # ---- NLP 1 ----------------------------------------------------------------------------------------
    @property
    def n_lambda(self) -> int:
        """Foot-force entries per interval [N]: SPACE_DIM per foot, feet in the robot's leg order."""
        return SPACE_DIM * self.n_feet

    @property
    def n_stage(self) -> int:
        """NLP 1 decision variables per interval: x_k, v_k, τ̃_k, λ̃_k (eq. 4)."""
        return self.nx + self.nv + self.n_tau + self.n_lambda

    @property
    def n_dyn_in(self) -> int:
        """Inputs of one interval (dynamics) kernel: x_k, v_k, τ̃_k, λ̃_k, x_{k+1}, v_{k+1}."""
        return self.n_stage + self.nx + self.nv

    @property
    def n_dyn_rows(self) -> int:
        """Rows of one interval kernel: inverse-dynamics defect (nv) and integration defect (nx)."""
        return self.nv + self.nx

    @property
    def n_knot_rows(self) -> int:
        """Rows of one knot kernel: foot positions [m], EE position [m], EE axis alignment (a cosine)."""
        return self.n_knot_ee_row + SPACE_DIM + 1

    @property
    def n_knot_ee_row(self) -> int:
        """First knot-kernel row of the EE position (after the foot positions); the axis row follows it."""
        return SPACE_DIM * self.n_feet

    @property
    def n_knot_params(self) -> int:
        """Parameters of one knot kernel: the EE axis in the EE frame and the target direction (world)."""
        return 6

    # ---- NLP 3 ----------------------------------------------------------------------------------------
    # Both formulations hold per interval a scalar (ρ̃_k) and a (n_lambda x n_cols) response matrix, row-major:
    # the paper's gain K̄_λ (n_cols = SPACE_DIM, Δλ = K̄_λ u) or the vertex responses Λ (n_cols = vertices, column v
    # the foot forces' change for the force r d_v).
    def n_gain(self, n_cols: int = SPACE_DIM) -> int:
        """Entries of the response matrix (foot-force entries x columns), row-major."""
        return self.n_lambda * n_cols

    def n_robust(self, n_cols: int = SPACE_DIM) -> int:
        """NLP 3 decision variables per interval: the scaled SUF (or vertex radius) ρ̃_k and the responses."""
        return 1 + self.n_gain(n_cols)

    @property
    def n_balance_rows(self) -> int:
        """Rows of eq. 18: the base rows of the dynamics for every disturbance direction."""
        return self.n_base * SPACE_DIM

    def n_rob_in(self, n_cols: int = SPACE_DIM) -> int:
        """Inputs of one robustness kernel: x_k, τ̃_k, λ̃_k, ρ̃_k and the responses."""
        return self.nx + self.n_tau + self.n_lambda + self.n_robust(n_cols)

    @property
    def n_rob_params(self) -> int:
        """Parameters of one robustness kernel: the friction-pyramid rows of every foot."""
        return self.n_feet * PYRAMID_ROWS * SPACE_DIM

    @property
    def n_rob_rows(self) -> int:
        """Rows of one (paper) robustness kernel: eq. 18, eq. 16 (every pyramid row), eq. 19 (+τ and −τ)."""
        return self.n_balance_rows + self.n_feet * PYRAMID_ROWS + 2 * self.n_tau

    @property
    def n_cut_in(self) -> int:
        """Inputs of the exact-cut kernel: x_k, τ̃_k, λ̃_k and the cut's own response Δλ̃."""
        return self.nx + self.n_tau + 2 * self.n_lambda

    @property
    def n_vertex_rows(self) -> int:
        """Rows of the vertex kernel per vertex: base rows, every pyramid row, one row per joint torque."""
        return self.n_base + self.n_feet * PYRAMID_ROWS + self.n_tau
