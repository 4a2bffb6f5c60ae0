"""High-level planning API: task name + start state (+ target) -> trajectory. No ROS.

    from roloma_planner.planner import plan
    result = plan("turn_wheel", q_start=robot.q_standing)
    result.trajectory.save("wheel.npz")
"""
from __future__ import annotations

import numpy as np

from roloma_planner.model.robot import RobotDescription, load_robot
from roloma_planner.tasks import get_task
from roloma_planner.nlp.exact_suf import vertex_radius_profile
from roloma_planner.nlp.transcription import SolveResult, print_progress, robust_formulation, solve
from roloma_planner.requests import Pose


def plan(task: str, q_start: np.ndarray | None = None, target: Pose | None = None,
         params: dict | None = None, objective: str = "baseline", robot: RobotDescription | None = None,
         solver: str | None = None, solver_options: dict | None = None, progress=print_progress,
         guess=None, start: str = "fixed", suf_floor: bool = True,
         robust_formulation: str | None = None) -> SolveResult:
    """Plan `task` from the configuration `q_start` (25, Pinocchio; default: standing).

    objective: "baseline" (NLP 1, min torque/force), "none" (NLP 1, feasibility) or "robust" (NLP 3).
    start: "fixed" (knot 0 is q_start, for execution from the current state) or "free" (only the
    footholds come from q_start; the initial posture at rest is optimised too, as in the paper).
    suf_floor (robust only): the baseline's value of NLP 3's robustness variable (the paper's SUF, or the vertex
    radius of the exact-robust formulation) is a per-mesh-point lower bound of NLP 3's.
    robust_formulation (robust only): "vertices" (exact-robust) or "paper"; default config/solver.yaml.
    Raises PlanningError (ValueError) for a request that cannot be posed (unknown task, bad parameter,
    unreachable target); a solver failure is returned as `success=False` with the last iterate.
    """
    robot = robot or load_robot()
    q_start = robot.q_standing if q_start is None else np.asarray(q_start, dtype=float)
    t = get_task(task)
    problem = t.problem(robot, q_start, target, params, objective, start=start)
    problem.robust_formulation = robust_formulation
    if objective != "robust":
        return solve(problem, guess=guess, solver=solver, options=solver_options, progress=progress)
    return solve_robust(problem, guess=guess, solver=solver, solver_options=solver_options, progress=progress,
                        floor=suf_floor)


# NLP 3 starts from the baseline's SUF solution scaled into the interior of the cones (the robustness
# rows are homogeneous in (ρ, K̄_λ)): an interior-point method converges far faster from there than
# from the optimal, active boundary.
WARM = 0.8


def solve_robust(problem, guess=None, solver=None, solver_options=None, progress=print_progress,
                 suf_frame: str | None = None, floor: bool = True, warm: float | None = None) -> SolveResult:
    """NLP 3, warm-started as the paper suggests: NLP 1 (baseline) first, its SUF analysis (conic,
    global per mesh point) gives ρ and K̄_λ, then NLP 3 from that point. The result's meta carries
    the baseline's solve statistics and SUF (`meta["baseline"]`)."""
    import copy
    import time

    from roloma_planner.nlp.robustness import suf_profile

    t0 = time.perf_counter()
    base_pb = copy.copy(problem)
    base_pb.objective = "baseline"
    if guess is None:
        r1 = solve(base_pb, solver=solver, options=solver_options, progress=progress)
        if not r1.success:
            r1.reason = "baseline (NLP 1) for the warm start failed: " + r1.reason
            return r1
        guess = r1.trajectory
        base_stats = r1.stats
    else:
        base_stats = guess.meta.get("solver", {})
    frame = suf_frame or problem.suf_frame or problem.ee_frame or problem.robot.ee_frame
    s1 = suf_profile(problem.robot, guess, frame)
    N = problem.n_intervals
    rob_pb = copy.copy(problem)
    rob_pb.objective = "robust"
    rob_pb.suf_frame = frame
    w = (1.0 if floor else WARM) if warm is None else warm
    rho, gains = s1.suf[:N], s1.K_lambda[:N].reshape(N, -1, 3)   # (N, 3 n_feet, 3): Δλ = K̄_λ u
    _, vertices = robust_formulation(problem.robust_formulation)
    if vertices:            # the baseline's own vertex radius and responses (one LP per mesh point)
        vr = vertex_radius_profile(problem.robot, guess, vertices, frame)
        rho, gains = vr.r[:N], vr.responses[:N].reshape(N, -1, vertices)
    if floor:
        rob_pb.suf_floor = rho
    res = solve(rob_pb, guess=guess, solver=solver, options=solver_options, progress=progress,
                suf_guess=(w * rho, w * gains))
    total = time.perf_counter() - t0
    res.stats["total_s"] = total
    res.stats["baseline_solve_s"] = base_stats.get("solve_s")
    if res.trajectory is not None:
        res.trajectory.meta["baseline"] = {"solver": base_stats, "suf": s1.suf.tolist(), "frame": frame,
                                           "suf_solve_s": s1.solve_s}
        if vertices:
            res.trajectory.meta["baseline"]["vertex_radius"] = vr.r.tolist()
        res.trajectory.meta["solver"]["total_s"] = total
    return res
