"""High-level planning API: task name + start state (+ target) -> trajectory. No ROS.

    from roloma_planner.planner import plan
    result = plan("turn_wheel", q_start=robot.q_standing)
    result.trajectory.save("wheel.npz")
"""
from __future__ import annotations

import math

import numpy as np

from roloma_planner.model.robot import RobotDescription, load_robot
from roloma_planner.model.terrain import Terrain
from roloma_planner.tasks import get_task
from roloma_planner.nlp.exact_suf import vertex_radius_profile
from roloma_planner.nlp.layout import Layout
from roloma_planner.nlp.transcription import SolveResult, print_progress, robust_formulation, solve
from roloma_planner.requests import Pose


def plan(task: str, q_start: np.ndarray | None = None, target: Pose | None = None,
         params: dict | None = None, objective: str = "baseline", robot: RobotDescription | None = None,
         solver: str | None = None, solver_options: dict | None = None, progress=print_progress,
         guess=None, start: str = "fixed", suf_floor: bool = True,
         robust_formulation: str | None = None, terrain: Terrain | None = None,
         exact_floor_rounds: int | None = None) -> SolveResult:
    """Plan `task` from the configuration `q_start` (25, Pinocchio; default: standing).

    objective: "baseline" (NLP 1, min torque/force), "none" (NLP 1, feasibility) or "robust" (NLP 3).
    start: "fixed" (knot 0 is q_start, for execution from the current state) or "free" (only the
    footholds come from q_start; the initial posture at rest is optimised too, as in the paper).
    suf_floor (robust only): the baseline's value of NLP 3's robustness variable (the paper's SUF, or the vertex
    radius of the exact-robust formulation) is a per-mesh-point lower bound of NLP 3's.
    robust_formulation (robust only): "vertices" (exact-robust) or "paper"; default config/solver.yaml.
    terrain: what the feet stand on (`roloma_planner.model.terrain`; default flat ground).
    exact_floor_rounds (robust, exact-robust formulation, floor on): re-solves with exact cuts so that the exact SUF
    is nowhere below the baseline's (`solve_robust`); default config/solver.yaml's nlp3.exact_floor_rounds.
    Raises PlanningError (ValueError) for a request that cannot be posed (unknown task, bad parameter,
    unreachable target); a solver failure is returned as `success=False` with the last iterate.
    """
    robot = robot or load_robot()
    q_start = robot.q_standing if q_start is None else np.asarray(q_start, dtype=float)
    t = get_task(task)
    problem = t.problem(robot, q_start, target, params, objective, start=start, terrain=terrain)
    problem.robust_formulation = robust_formulation
    if objective != "robust":
        return solve(problem, guess=guess, solver=solver, options=solver_options, progress=progress)
    return solve_robust(problem, guess=guess, solver=solver, solver_options=solver_options, progress=progress,
                        floor=suf_floor, exact_floor_rounds=exact_floor_rounds)


# NLP 3 starts from the baseline's SUF solution scaled into the interior of the cones (the robustness
# rows are homogeneous in (ρ, K̄_λ)): an interior-point method converges far faster from there than
# from the optimal, active boundary.
WARM = 0.8


def solve_robust(problem, guess=None, solver=None, solver_options=None, progress=print_progress,
                 suf_frame: str | None = None, floor: bool = True, warm: float | None = None,
                 exact_floor_rounds: int | None = None) -> SolveResult:
    """NLP 3, warm-started as the paper suggests: NLP 1 (baseline) first, its SUF analysis (conic,
    global per mesh point) gives ρ and K̄_λ, then NLP 3 from that point. The result's meta carries
    the baseline's solve statistics and SUF (`meta["baseline"]`). exact_floor_rounds (exact-robust with the floor):
    re-solves with exact cuts (`_exact_floor`), default the problem's, else config/solver.yaml's
    nlp3.exact_floor_rounds."""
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
    if exact_floor_rounds is None:
        exact_floor_rounds = problem.exact_floor_rounds
    if exact_floor_rounds is None:
        from roloma_planner.nlp.solver_settings import load_solver_settings

        exact_floor_rounds = int(load_solver_settings().nlp3.exact_floor_rounds)
    if vertices and floor and res.success:      # with 0 rounds: the exact SUF against the baseline's, measured
        res = _exact_floor(rob_pb, guess, res, exact_floor_rounds, frame, solver, solver_options, progress)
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


EXACT_FLOOR_TOL = 1e-3      # [N] a mesh point is below the baseline if its exact SUF is lower by more than this


def points_below_baseline(suf_exact, baseline_suf_exact) -> int:
    """How many mesh points of a plan's exact SUF [N] are below the baseline's (by more than EXACT_FLOOR_TOL)."""
    return int(np.count_nonzero(np.asarray(suf_exact) < np.asarray(baseline_suf_exact) - EXACT_FLOOR_TOL))
EXACT_CUT_MARGIN = 2e-3     # relative: a cut asks this much more than the baseline's exact SUF
EXACT_CUT_DIRECTIONS = 4    # cuts per mesh point and round: the worst direction and the next hull facets nearer than
                            # the cut's force, each at least EXACT_CUT_SPREAD apart
EXACT_CUT_SPREAD = 0.1      # [rad]
EXACT_CUT_NEAR = 1e-2       # relative: cuts also go where the plan is less than this above the baseline (measured on
                            # the wheel and lever at 25 Hz: 2 re-solves instead of 2-3, 15 s instead of 17-20 s)


def _exact_floor(rob_pb, guess, res: SolveResult, rounds: int, frame: str, solver, solver_options,
                 progress) -> SolveResult:
    """Keep the exact-robust plan's exact SUF at or above the baseline's (`guess`) at every mesh point: the vertex
    radius floor alone does not (the exact SUF is only certified >= ratio x it). Up to `rounds` times: at each
    mesh point k where the plan's exact SUF is below the baseline's (or less than EXACT_CUT_NEAR above it), add exact
    cuts (`Problem.exact_cuts`: the force (1 + EXACT_CUT_MARGIN) x the baseline's exact SUF along the plan's worst
    direction at k and its nearer hull facets, `_cut_directions`, each resisted by a response of its own) and
    re-solve from the plan's primal-dual point. The baseline resists every cut but for the margin: a re-solve that
    fails is tried once more with the cuts at the baseline's exact SUF itself (and so are the later rounds), and one
    that fails then leaves the previous plan. With the start fixed, mesh point 0's cuts never carry the margin (its
    pose is given). Returns the last successful solve, its solve time and iterations those of all solves;
    stats["exact_floor"] says how many re-solves and cuts were used, how many mesh points are still below and the
    two exact SUF means [N] (or the exact SUF analysis's error, which ends the rounds with the last plan it
    analysed). With `rounds` 0 it only measures the plan against the baseline."""
    import time

    from roloma_planner.nlp.exact_suf import exact_suf_profile

    robot = rob_pb.robot
    n_lambda = Layout.of(robot).n_lambda
    t0 = time.perf_counter()
    solve_s, iterations = res.solve_time_s, res.iterations
    first = {"first_solve_s": res.solve_time_s, "first_iterations": res.iterations}
    try:
        base = exact_suf_profile(robot, guess, frame).suf
        ex = exact_suf_profile(robot, res.trajectory, frame, keep_facets=rounds > 0)
    except RuntimeError as e:       # the analysis did not converge: NLP 3's plan stands as it is
        res.stats["exact_floor"] = {"error": str(e), "rounds": 0}
        res.trajectory.meta["solver"]["exact_floor"] = res.stats["exact_floor"]
        return res
    first["margin_before_n"] = float(np.min(ex.suf - base))
    cut_force = (1.0 + EXACT_CUT_MARGIN) * base        # [N] per mesh point: what a cut there asks
    if rob_pb.start == "fixed":     # mesh point 0's pose is given: asking more than the baseline there can be
        cut_force[0] = base[0]      # infeasible (10 Hz wheel, offset (0.06 m, 0 m, -3.3 deg))
    cuts, used = list(rob_pb.exact_cuts), 0       # the cuts of `res`'s problem
    for rnd in range(1, rounds + 1):
        if not points_below_baseline(ex.suf, base):
            break
        # cut where the plan is below and where it is about to be (the re-solve moves what is not held)
        dips = np.nonzero(ex.suf < base + EXACT_CUT_NEAR * base)[0]
        old = np.asarray(res.trajectory.meta["nlp3"].get("cut_responses", []), dtype=float).reshape(len(cuts),
                                                                                                     n_lambda)
        # with the margin; a re-solve that fails is tried once more without it (the baseline resists those cuts),
        # and the later rounds go without it too
        while True:
            r2, pb = _resolve_with_cuts(rob_pb, res, cuts, old, dips, ex, cut_force, frame, solver, solver_options,
                                        progress)
            solve_s, iterations = solve_s + r2.solve_time_s, iterations + max(r2.iterations, 0)
            if r2.success or cut_force is base:
                break
            first["failed_resolves"] = first.get("failed_resolves", 0) + 1
            cut_force = base
        if not r2.success:
            break
        try:
            ex_r2 = exact_suf_profile(robot, r2.trajectory, frame, keep_facets=True)
        except RuntimeError as e:
            first["error"] = str(e)
            break
        res, ex, cuts, used = r2, ex_r2, pb.exact_cuts, rnd
    below = points_below_baseline(ex.suf, base)
    # the NLP 3 solve is all of them: times and iterations summed
    res.solve_time_s, res.iterations = solve_s, iterations
    res.stats.update(solve_s=solve_s, iterations=iterations)
    res.stats["exact_floor"] = {"rounds": used, "cuts": len(res.trajectory.meta["nlp3"].get("exact_cuts", [])),
                                "points_below": below, "margin_after_n": float(np.min(ex.suf - base)),
                                "rounds_allowed": int(rounds), "baseline_mean_n": float(base.mean()),
                                "plan_mean_n": float(ex.suf.mean()), "time_s": time.perf_counter() - t0, **first}
    res.trajectory.meta["solver"].update(solve_s=solve_s, iterations=iterations,
                                         exact_floor=res.stats["exact_floor"])
    res.trajectory.meta["nlp3"].update(suf_exact=ex.suf.tolist(), baseline_suf_exact=base.tolist())  # [N], at frame
    return res


def plan_exact_suf(robot: RobotDescription, traj) -> np.ndarray:
    """The exact SUF [N] of a plan at the end effector, per mesh point: the profile an exact-robust plan carries
    from `_exact_floor` (`meta["nlp3"]["suf_exact"]`, measured at its SUF frame) when that is the end effector and
    the mesh is the plan's, else computed (`exact_suf_profile`)."""
    from roloma_planner.nlp.exact_suf import exact_suf_profile

    nlp3 = traj.meta.get("nlp3", {})
    if nlp3.get("frame") == robot.ee_frame and len(nlp3.get("suf_exact", ())) == len(traj.t):
        return np.asarray(nlp3["suf_exact"], dtype=float)
    return exact_suf_profile(robot, traj).suf


def _resolve_with_cuts(rob_pb, res: SolveResult, cuts: list, old: np.ndarray, dips: np.ndarray, ex,
                       force: np.ndarray, frame: str, solver, solver_options, progress):
    """(result, problem) of one re-solve: `rob_pb` with the cuts of `res` (`cuts`, their responses `old`) and new
    ones at the mesh points `dips`, of `force` [N] per mesh point along `_cut_directions`, from `res`'s primal-dual
    point for everything but the new cuts' responses (guessed by `_cut_response`)."""
    import copy

    new = [(int(k), force[k] * u) for k in dips for u in _cut_directions(ex, int(k), force[k])]
    pb = copy.copy(rob_pb)
    pb.exact_cuts = cuts + new
    cut_guess = np.vstack([old] + [_cut_response(rob_pb.robot, res.trajectory, k, f, frame) for k, f in new])
    r2 = solve(pb, guess=res.trajectory, solver=solver, options=solver_options, progress=progress,
               cut_guess=cut_guess, warm_start=res)
    return r2, pb


def _cut_directions(ex, k: int, force: float) -> list[np.ndarray]:
    """Unit directions (world) of the cuts at mesh point k of the exact SUF analysis `ex` (with facets): its worst
    direction, then the normals of its hull's facets nearer than `force` [N] (where the plan may not resist the
    cut's force: the hull lies inside the polytope of resisted forces), nearest first, each at least EXACT_CUT_SPREAD
    from those taken, up to EXACT_CUT_DIRECTIONS."""
    out = [np.asarray(ex.direction[k], dtype=float)]
    normals, dist = ex.facets.get(k, (np.zeros((0, 3)), np.zeros(0)))
    cos_min = math.cos(EXACT_CUT_SPREAD)
    for n, d in zip(normals, dist):
        if len(out) >= EXACT_CUT_DIRECTIONS or d >= force:
            break
        if all(float(np.dot(n, u)) < cos_min for u in out):
            out.append(np.asarray(n, dtype=float))
    return out


def _cut_response(robot: RobotDescription, traj, k: int, force: np.ndarray, frame: str) -> np.ndarray:
    """A guess of the response (n_lambda,) [N] with which interval k of `traj` resists `force` (world): the
    response to the largest force along it the plan resists (an LP), scaled up to the force (the base rows are
    then met, the friction and torque rows nearly)."""
    from roloma_planner.nlp.oracles import direction_sweep_response, mesh_point_inputs

    q, tau, lam, stance, normals, mu = mesh_point_inputs(robot, traj, k)
    F = float(np.linalg.norm(force))
    alpha, dlam = direction_sweep_response(robot, q, tau, lam, stance, frame, force / F, normals, mu)
    return (dlam * (F / alpha) if alpha > 0 else dlam).reshape(-1)
