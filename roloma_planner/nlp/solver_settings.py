"""The schema of config/solver.yaml: the NLP solver of NLP 1 (baseline) and NLP 3 (robust), the
objective weights, and the solver's own options (passed to CasADi's nlpsol plugin as they are; IPOPT
checks their names and values, and `roloma_planner.validation` the overrides a request may set).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from roloma_planner.schema import ConfigFile

ROBUST_FORMULATIONS = ("vertices", "paper")     # NLP 3: exact-robust (`nlp.directions`), the paper's K̄


@dataclass(frozen=True)
class Nlp1Weights:
    """Baseline objective: h Σ_k w_tau |τ/τ_max|² + w_lam |λ/(m g)|²."""

    tau: float
    lam: float


@dataclass(frozen=True)
class Nlp3Weights:
    """Robust objective: -rho mean(SUF / 100 N) + the baseline terms with these weights."""

    rho: float
    tau: float
    lam: float


@dataclass(frozen=True)
class Nlp1:
    solver: str                # the CasADi nlpsol plugin (only ipopt accepts the exact derivatives)
    weights: Nlp1Weights
    ipopt: dict[str, Any]      # the plugin's options


@dataclass(frozen=True)
class Nlp3:
    solver: str
    formulation: str           # "vertices" (exact-robust, `nlp.directions`) or "paper" (the linear response K̄)
    vertices: int              # force directions of the vertex formulation (6, 12 or 42)
    exact_floor_rounds: int    # vertices + floor: re-solves with exact cuts until no interval is below the baseline
    mu_init_intervals: int     # ipopt.mu_init is for a plan of this many intervals; scaled by it / N (`solver_options`)
    weights: Nlp3Weights
    ipopt: dict[str, Any]


@dataclass(frozen=True)
class SolverSettings(ConfigFile):
    """config/solver.yaml."""

    FILE = "solver"

    nlp1: Nlp1
    nlp3: Nlp3


load_solver_settings = SolverSettings.load
