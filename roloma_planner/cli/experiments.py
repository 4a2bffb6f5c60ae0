"""The paper's experiments as functions that return data (no files, no plots: see `reproduce`).

    from roloma_planner.cli import experiments as ex
    e= ex.wheel_lever("turn_wheel", rate_hz=25.0)
    e.metrics["increase_pct"], e.runs["baseline"].suf.suf, e.runs["proposed"].checks

Every experiment solves its problems, analyses every resulting trajectory independently (the SUF with
`robustness.suf_profile`, the conic NLP 2, on the returned trajectory — never the NLP 3 variables ρ —
and the physics with `verify.check_trajectory`) and returns an `Experiment`: one `Run` per version of
the problem, a dict of metrics and the paper's figures for comparison (`PAPER`).

- `wheel_lever`            Sec. 4.3 / Fig. 4: baseline (NLP 1) vs proposed (NLP 3), hand wheel or lever.
- `contact_switching`      Sec. 4.5 / Fig. 6: the right-hind foot is lifted while the gripper holds still.
- `footstep_optimisation`  Sec. 5 / Fig. 9-10: nominal / baseline / proposed with foothold xy optimised.
- `rope_pull`              Sec. 4.6 / Fig. 8: loco-manipulation, rope pulled while stepping backwards.
- `bucket_weights`         Sec. 4.6: the rope pull executed with the bucket heavier each trial until it fails.

NLP 3 ("proposed") is always warm-started from the baseline trajectory of the same experiment (the
baseline is solved once and is the comparison), via `planner.solve_robust(guess=...)`.
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from roloma_planner.planner import solve_robust
from roloma_planner.model.robot import RobotDescription, load_robot
from roloma_planner.nlp.exact_suf import ExactSufResult, exact_suf_profile
from roloma_planner.nlp.robustness import SufResult, suf_profile
from roloma_planner.trajectory import Trajectory
from roloma_planner.nlp.transcription import Problem, SolveResult, solve
from roloma_planner.nlp.verify import check_trajectory

# Ferrolho et al. 2023: what the paper reports for each experiment (N unless stated).
PAPER = {
    "turn_wheel": {"baseline_min": 56.0, "baseline_max": 66.0, "proposed_min": 73.0, "proposed_max": 76.0,
                   "increase_pct": 24.0, "source": "Sec. 4.3.1, Fig. 4c left"},
    "pull_lever": {"baseline_min": 50.0, "baseline_max": 69.0, "proposed_min": 68.0, "proposed_max": 75.0,
                   "increase_pct": 18.0, "source": "Sec. 4.3.2, Fig. 4c right"},
    "contact_switching": {"source": "Sec. 4.5, Fig. 6",
                          "claim": "both SUFs drop while the right-hind foot is in the air and recover after; "
                                   "the optimised (NLP 3) one is above the baseline (NLP 1)"},
    "footstep": {"nominal": 58.0, "baseline": 57.0, "proposed": 76.0,
                 "measured_on_robot": {"proposed": 60.0, "note": "about 33 % above nominal and baseline; "
                                                                  "21-22 % below the predicted SUFs"},
                 "source": "Sec. 5, Fig. 9-11",
                 "claim": "the proposed version has the larger support polygon and its CoM lies further "
                          "from the polygon's centre"},
    "pick_up": {"source": "Sec. 3.4.3, Fig. 5",
                "claim": "the SUF decreases whichever leg is faulted (its torques at their limits, its force at the "
                         "friction cone's boundary), and the four faulted profiles differ slightly"},
    "gate_on_ramp": {"source": "Sec. 4.1 (the facility's gate, pushed standing on a ramp)",
                     "claim": "the gate is pushed open while the robot stands on the ramp"},
    "rope_pull": {"source": "Sec. 4.6, Fig. 7-8", "lifted_kg": 4.1, "failed_kg": 5.1,
                  "claim": "the SUF dips while a foot is in the air (one dip per step)"},
}

# NLP 3 formulation -> the run's label in an experiment
ROBUST_RUNS = {"paper": "proposed", "vertices": "exact-robust"}


@dataclass
class Run:
    """One solved version of an experiment's problem, analysed independently."""

    label: str
    success: bool
    status: str
    trajectory: Trajectory | None
    suf: SufResult | None               # suf_profile of `trajectory` (conic NLP 2, at the SUF frame)
    checks: dict                        # verify.check_trajectory
    iterations: int
    solve_s: float                      # solver wall time of this problem
    total_s: float                      # incl. the warm start (NLP 1 + SUF analysis) for NLP 3
    stats: dict = field(default_factory=dict)
    suf_exact: ExactSufResult | None = None   # the exact SUF of `trajectory` (same frame)

    @property
    def exact_values(self) -> np.ndarray:
        return self.suf_exact.suf if self.suf_exact is not None else np.zeros(0)

    @property
    def t(self) -> np.ndarray:
        return self.suf.t if self.suf is not None else np.zeros(0)

    @property
    def suf_values(self) -> np.ndarray:
        return self.suf.suf if self.suf is not None else np.zeros(0)

    def summary(self) -> dict:
        s = self.suf_values
        e = self.exact_values
        out = {"label": self.label, "success": self.success, "status": self.status,
               "iterations": self.iterations, "solve_s": self.solve_s, "total_s": self.total_s,
               "suf_mean": float(s.mean()) if s.size else math.nan,
               "suf_min": float(s.min()) if s.size else math.nan,
               "suf_max": float(s.max()) if s.size else math.nan,
               "suf_exact_mean": float(e.mean()) if e.size else math.nan,
               "suf_exact_min": float(e.min()) if e.size else math.nan}
        for k in ("eom_rel", "stance_drift", "ee_pos_err", "ee_angle_err", "friction_viol", "tau_viol",
                  "swing_force", "swing_min_height", "swing_max_height"):
            out[k] = self.checks.get(k)
        for k in ("n_vars", "n_constraints", "jac_nnz"):
            out[k] = self.stats.get(k)
        return out


@dataclass
class Experiment:
    name: str
    runs: dict[str, Run]
    metrics: dict
    paper: dict
    settings: dict
    extra: dict = field(default_factory=dict)

    @property
    def success(self) -> bool:
        return all(r.success for r in self.runs.values())


# ---- helpers ----------------------------------------------------------------------------------------
def _log(progress, msg: str) -> None:
    if progress is not None:
        progress(msg)


def _run(robot: RobotDescription, label: str, res: SolveResult, frame: str | None,
         total_s: float | None = None) -> Run:
    traj = res.trajectory
    try:
        suf = suf_profile(robot, traj, frame) if traj is not None else None
        exact = exact_suf_profile(robot, traj, frame) if traj is not None else None
        checks = check_trajectory(robot, traj) if traj is not None else {}
    except ValueError:          # a diverged last iterate (NaN): nothing to analyse
        suf, exact, checks = None, None, {}
    return Run(label, bool(res.success), res.status, traj, suf, checks, int(res.iterations),
               float(res.solve_time_s), float(res.solve_time_s if total_s is None else total_s), dict(res.stats),
               exact)


def baseline_and_proposed(robot: RobotDescription, problem: Problem, *, floor: bool = False,
                          warm: float | None = 0.8, progress=None, solver_options: dict | None = None,
                          nlp3_options: dict | None = None, frame: str | None = None,
                          labels=("baseline", "proposed")) -> tuple[Run, Run]:
    """NLP 1 with the baseline objective, then NLP 3 (of `problem.robust_formulation`) warm-started from it
    (`solve_robust`).

    solver_options go to both solves, nlp3_options to NLP 3 only (on top of config/solver.yaml's `nlp3`)."""
    pb1 = copy.copy(problem)
    pb1.objective = "baseline"
    _log(progress, f"{problem.task or 'problem'}: NLP 1 (baseline), {problem.n_intervals} intervals")
    r1 = solve(pb1, options=solver_options, progress=None)
    base = _run(robot, labels[0], r1, frame)
    _log(progress, f"  baseline: {r1.status}, {r1.iterations} it, {r1.solve_time_s:.1f} s, "
                   f"SUF mean {np.mean(base.suf_values):.1f} N")
    if not r1.success:
        failed = Run(labels[1], False, "baseline failed", None, None, {}, 0, 0.0, 0.0, {})
        return base, failed
    return base, robust_run(robot, problem, base, labels[1], floor=floor, warm=warm, progress=progress,
                            solver_options=solver_options, nlp3_options=nlp3_options, frame=frame)


def robust_run(robot: RobotDescription, problem: Problem, base: Run, label: str, *, formulation: str | None = None,
               floor: bool = False, warm: float | None = 0.8, progress=None, solver_options: dict | None = None,
               nlp3_options: dict | None = None, frame: str | None = None) -> Run:
    """NLP 3 of `formulation` (default `problem.robust_formulation`) warm-started from the baseline run `base`."""
    pb3 = copy.copy(problem)
    pb3.objective = "robust"
    if formulation is not None:
        pb3.robust_formulation = formulation
    _log(progress, f"{problem.task or 'problem'}: NLP 3 ({label}, {pb3.robust_formulation or 'configured'} "
                   f"formulation), floor={floor}, warm={warm}, start={pb3.start}")
    t0 = time.perf_counter()
    opts3 = {**(solver_options or {}), **(nlp3_options or {})}
    r3 = solve_robust(pb3, guess=base.trajectory, solver_options=opts3, progress=None,
                      suf_frame=frame, floor=floor, warm=warm)
    total = time.perf_counter() - t0 + base.solve_s
    prop = _run(robot, label, r3, frame, total)
    prop.stats["total_s"] = total
    _log(progress, f"  {label}: {r3.status}, {r3.iterations} it, {r3.solve_time_s:.1f} s "
                   f"(total {total:.1f} s), SUF mean {np.mean(prop.suf_values):.1f} N, exact "
                   f"{np.mean(prop.exact_values):.1f} N")
    return prop


def comparison_metrics(base: np.ndarray, prop: np.ndarray, tol: float = 1e-6) -> dict:
    """Mean/min/max of both SUF profiles, the increase of the mean, the mean of the per-point
    increases, the smallest per-point margin and whether the proposed is above at every point."""
    base, prop = np.asarray(base, float), np.asarray(prop, float)
    if base.size == 0 or prop.size != base.size:
        return {}
    return {"baseline_mean": float(base.mean()), "baseline_min": float(base.min()),
            "baseline_max": float(base.max()), "proposed_mean": float(prop.mean()),
            "proposed_min": float(prop.min()), "proposed_max": float(prop.max()),
            "increase_pct": float(100.0 * (prop.mean() / base.mean() - 1.0)),
            "mean_pointwise_increase_pct": float(np.mean(100.0 * (prop / np.maximum(base, 1e-9) - 1.0))),
            "min_margin": float(np.min(prop - base)), "dominates": bool(np.all(prop >= base - tol))}


def _task(name: str):
    """Task instance by name; the new tasks need not be registered in `tasks.TASKS`."""
    from roloma_planner.tasks import TASKS

    if name in TASKS:
        return TASKS[name]()
    if name == "raise_foot":
        from roloma_planner.tasks.raise_foot import RaiseFoot
        return RaiseFoot()
    if name == "pull_rope":
        from roloma_planner.tasks.pull_rope import PullRope
        return PullRope()
    from roloma_planner.tasks import get_task
    return get_task(name)


def _q_start(robot: RobotDescription, base_offset) -> np.ndarray:
    x, y, yaw_deg = base_offset
    return robot.standing(float(x), float(y), math.radians(float(yaw_deg)))


# ---- Sec. 4.3: wheel and lever -------------------------------------------------------------------------
def wheel_lever(task: str = "turn_wheel", rate_hz: float = 25.0, start: str = "free", floor: bool = False,
                warm: float | None = 0.8, base_offset=(0.0, 0.0, 0.0), params: dict | None = None,
                robot: RobotDescription | None = None, progress=None,
                solver_options: dict | None = None, nlp3_options: dict | None = None,
                posture_bound_every: int = 0, formulations=("paper",),
                exact_floor_rounds: int | None = None) -> Experiment:
    """Baseline (min torque/force, NLP 1) vs proposed (max SUF, NLP 3) for `turn_wheel` or
    `pull_lever` from the standing pose moved by base_offset (x [m], y [m], yaw [deg]).

    With start="free" the gripper is on the wheel / lever handle from the first mesh point
    (reach_time 0, unless params say otherwise) and the initial posture is optimised, as in the
    paper's Fig. 4 (whose trajectories start grasping). Otherwise the task's reach phase is kept.
    posture_bound_every > 0: also the exact SUF's bound over every posture at every n-th mesh point.
    formulations: the NLP 3 formulations to solve from the same baseline: "paper" (run "proposed", the paper's
    linear response) and/or "vertices" (run "exact-robust"); metrics "exact" / "exact_robust" compare their exact
    SUF with the baseline's. exact_floor_rounds: the exact-robust NLP 3's re-solves with exact cuts when the floor
    is on (`planner.solve_robust`; None: config/solver.yaml)."""
    robot = robot or load_robot()
    t = _task(task)
    pr = dict(params or {})
    pr["rate_hz"] = rate_hz
    if start == "free":
        pr.setdefault("reach_time", 0.0)
    pb = t.problem(robot, _q_start(robot, base_offset), None, pr, "robust", start=start)
    pb.exact_floor_rounds = exact_floor_rounds
    unknown = set(formulations) - set(ROBUST_RUNS)
    if unknown or not formulations:
        raise ValueError(f"formulations must be among {', '.join(ROBUST_RUNS)}, not {sorted(unknown)}")
    first, *others = formulations
    pb.robust_formulation = first
    base, prop = baseline_and_proposed(robot, pb, floor=floor, warm=warm, progress=progress,
                                       solver_options=solver_options, nlp3_options=nlp3_options,
                                       labels=("baseline", ROBUST_RUNS[first]))
    runs = {"baseline": base, prop.label: prop}
    for form in others:
        if base.success:
            runs[ROBUST_RUNS[form]] = robust_run(robot, pb, base, ROBUST_RUNS[form], formulation=form, floor=floor,
                                                 warm=warm, progress=progress, solver_options=solver_options,
                                                 nlp3_options=nlp3_options)
    prop = runs.get("proposed", prop)
    metrics = comparison_metrics(base.suf_values, prop.suf_values) if prop.success else {}
    for label, key in (("proposed", "exact"), ("exact-robust", "exact_robust")):
        r = runs.get(label)
        if r is not None and r.success:
            metrics[key] = comparison_metrics(base.exact_values, r.exact_values)
    if posture_bound_every and base.success:
        metrics["posture_bound"] = posture_bound_metrics(robot, base, prop if prop.success else None,
                                                         posture_bound_every)
    settings = {"task": task, "rate_hz": rate_hz, "start": start, "floor": floor, "warm": warm,
                "base_offset": list(base_offset), "params": pr}
    return Experiment(task, runs, metrics, PAPER.get(task, {}), settings)


def posture_bound_metrics(robot: RobotDescription, base: Run, prop: Run | None, every: int) -> dict:
    """The exact SUF's upper bound over every posture with the baseline's footholds and end-effector points
    (`suf_bound.posture_bound`) beside both plans' exact SUF at the same mesh points: the largest increase of the
    mean any robust objective could reach with the footholds fixed."""
    from roloma_planner.nlp.suf_bound import posture_bound

    b = posture_bound(robot, base.trajectory, every=every)
    k = b.knots
    out = {"knots": k.tolist(), "bound": b.bound.tolist(), "bound_mean": float(b.bound.mean()),
           "baseline_exact_mean": float(base.suf_exact.suf[k].mean()),
           "max_increase_pct": float(100.0 * (b.bound.mean() / base.suf_exact.suf[k].mean() - 1.0))}
    if prop is not None and prop.suf_exact is not None:
        out["proposed_exact_mean"] = float(prop.suf_exact.suf[k].mean())
        out["proposed_increase_pct"] = float(100.0 * (out["proposed_exact_mean"] / out["baseline_exact_mean"] - 1.0))
    return out


# ---- Sec. 4.5: making and breaking contacts -------------------------------------------------------------
def swing_window_metrics(suf: np.ndarray, k0: int, k1: int, first: int = 0) -> dict:
    """Mean SUF before (mesh points first..k0-1), during (k0..k1-1: the foot is in the air on the
    mesh point's interval) and after (k1..end) a swing on intervals [k0, k1)."""
    suf = np.asarray(suf, float)
    before, during, after = suf[first:k0], suf[k0:k1], suf[k1:]
    out = {"before_mean": float(before.mean()), "during_mean": float(during.mean()),
           "after_mean": float(after.mean()), "during_min": float(during.min())}
    out["drop"] = out["before_mean"] - out["during_mean"]
    out["recovery"] = out["after_mean"] - out["during_mean"]
    return out


def contact_switching(rate_hz: float = 20.0, start: str = "free", floor: bool = False, warm: float | None = 0.8,
                      params: dict | None = None, robot: RobotDescription | None = None, progress=None,
                      solver_options: dict | None = None, nlp3_options: dict | None = None) -> Experiment:
    """raise_foot: the right-hind foot lifts off and lands again while the gripper holds a point;
    baseline (NLP 1, then NLP 2 for its SUF) vs optimised (NLP 3). With start="free" the gripper holds
    the point from the first mesh point (reach_time 0), as in the paper."""
    robot = robot or load_robot()
    t = _task("raise_foot")
    pr = dict(params or {})
    pr["rate_hz"] = rate_hz
    if start == "free":
        pr.setdefault("reach_time", 0.0)
    pb = t.problem(robot, robot.q_standing, None, pr, "robust", start=start)
    k0, k1 = pb.task_params["swing_intervals"]
    foot = pb.task_params["swing_foot_index"]
    base, prop = baseline_and_proposed(robot, pb, floor=floor, warm=warm, progress=progress,
                                       solver_options=solver_options, nlp3_options=nlp3_options)
    reach_knot = min(tg.knot for tg in pb.ee_targets)
    metrics = {}
    for lab, r in (("baseline", base), ("proposed", prop)):
        if r.suf is not None:
            m = swing_window_metrics(r.suf_values, k0, k1, reach_knot)
            m["swing_force"] = r.checks.get("swing_force")
            m["swing_min_height"] = r.checks.get("swing_min_height")
            m["swing_max_height"] = r.checks.get("swing_max_height")
            metrics[lab] = m
    if prop.success:
        metrics["comparison"] = comparison_metrics(base.suf_values, prop.suf_values)
    h = pb.h
    extra = {"swing_intervals": [k0, k1], "swing_time": [k0 * h, k1 * h], "swing_foot": robot.legs[foot],
             "reach_knot": reach_knot}
    settings = {"task": "raise_foot", "rate_hz": rate_hz, "start": start, "floor": floor, "warm": warm,
                "params": pr}
    return Experiment("contact_switching", {"baseline": base, "proposed": prop}, metrics,
                      PAPER["contact_switching"], settings, extra)


# ---- Sec. 5: foothold optimisation ---------------------------------------------------------------------
def support_polygon(footholds: np.ndarray, legs=("LF", "LH", "RF", "RH")) -> np.ndarray:
    """(4, 2) foothold xy in polygon order LF, RF, RH, LH (counter-clockwise from above for a
    standing quadruped: LF front-left ... LH hind-left)."""
    order = [legs.index(leg) for leg in ("LF", "LH", "RH", "RF")]
    return np.asarray(footholds, float)[order, :2]


def polygon_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return float(0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def point_polygon_distance(p: np.ndarray, poly: np.ndarray) -> float:
    """Signed distance of the 2D point p to the edges of the convex polygon (> 0 inside)."""
    n = len(poly)
    c = poly.mean(axis=0)
    best = math.inf
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        nrm = np.array([e[1], -e[0]]) / np.linalg.norm(e)
        if np.dot(c - a, nrm) < 0:
            nrm = -nrm
        best = min(best, float(np.dot(p - a, nrm)))
    return best


def com_xy(robot: RobotDescription, q: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    d = robot.model.createData()
    return np.asarray(pin.centerOfMass(robot.model, d, np.asarray(q, float)))[:2].copy()


def final_footholds(traj: Trajectory) -> np.ndarray:
    """(4, 3) foothold of every foot's last stance phase (the optimised one if footholds are free)."""
    out = np.zeros((len(traj.meta["legs"]), 3))
    last = {}
    for ph in traj.meta["stance_phases"]:
        if ph["foot"] not in last or ph["start"] > last[ph["foot"]]["start"]:
            last[ph["foot"]] = ph
    for f, ph in last.items():
        out[f] = ph["foothold"]
    return out


def footstep_optimisation(rate_hz: float = 20.0, start: str = "free", warm: float | None = 0.8,
                          floor: bool = False, params: dict | None = None, foothold_box: float = 0.15,
                          robot: RobotDescription | None = None, progress=None,
                          solver_options: dict | None = None, nlp3_options: dict | None = None,
                          formulations=("paper",)) -> Experiment:
    """reach_point in three versions: nominal (leg joints fixed at the standing angles, footholds
    fixed, no objective), baseline (footholds optimised, min torque/force), proposed (footholds
    optimised, max SUF, NLP 3 warm-started from the baseline). SUF reported at the final (hold)
    mesh point and as the mean over the hold phase. formulations as `wheel_lever` ("vertices": also the
    exact-robust NLP 3 with the footholds optimised, run "exact-robust")."""
    robot = robot or load_robot()
    t = _task("reach_point")
    pr = dict(params or {})
    pr["rate_hz"] = rate_hz
    q0 = robot.q_standing
    pb = t.problem(robot, q0, None, pr, "none", start=start)
    legs_fixed = {j: float(q0[7 + j]) for leg in robot.legs for j in robot.leg_joint_indices(leg)}
    nom_pb = copy.copy(pb)
    nom_pb.objective = "none"
    nom_pb.fixed_joints = legs_fixed
    _log(progress, "footstep: nominal (legs fixed at standing, feasibility)")
    rn = solve(nom_pb, options=solver_options, progress=None)
    nominal = _run(robot, "nominal", rn, None)
    _log(progress, f"  nominal: {rn.status}, {rn.iterations} it, SUF final {nominal.suf_values[-1]:.1f} N")
    opt_pb = copy.copy(pb)
    opt_pb.optimize_footholds = True
    opt_pb.foothold_box = foothold_box
    first, *others = formulations
    opt_pb.robust_formulation = first
    base, prop = baseline_and_proposed(robot, opt_pb, floor=floor, warm=warm, progress=progress,
                                       solver_options=solver_options, nlp3_options=nlp3_options,
                                       labels=("baseline", ROBUST_RUNS[first]))
    runs = {"nominal": nominal, "baseline": base, prop.label: prop}
    for form in others:
        if base.success:
            runs[ROBUST_RUNS[form]] = robust_run(robot, opt_pb, base, ROBUST_RUNS[form], formulation=form,
                                                 floor=floor, warm=warm, progress=progress,
                                                 solver_options=solver_options, nlp3_options=nlp3_options)
    hold_knot = min(tg.knot for tg in pb.ee_targets)
    given = robot.foot_positions(q0)
    metrics, extra = {}, {"given_footholds": given.tolist(), "hold_knot": hold_knot,
                          "target": list(pb.task_params["target_position"])}
    for lab, r in runs.items():
        if r.trajectory is None:
            continue
        fh = final_footholds(r.trajectory)
        poly = support_polygon(fh, robot.legs)
        com = com_xy(robot, r.trajectory.q[-1])
        s = r.suf_values
        x = r.exact_values
        metrics[lab] = {"suf_final": float(s[-1]), "suf_hold_mean": float(s[hold_knot:].mean()),
                        "suf_hold_min": float(s[hold_knot:].min()),
                        "exact_final": float(x[-1]) if x.size else math.nan,
                        "exact_hold_mean": float(x[hold_knot:].mean()) if x.size else math.nan,
                        "foothold_shift_max": float(np.linalg.norm((fh - given)[:, :2], axis=1).max()),
                        "support_area": polygon_area(poly), "com_xy": com.tolist(),
                        "com_margin": point_polygon_distance(com, poly),
                        "com_from_centre": float(np.linalg.norm(com - poly.mean(axis=0)))}
        extra[lab] = {"footholds": fh.tolist(), "polygon": poly.tolist(), "com_xy": com.tolist()}
    settings = {"task": "reach_point", "rate_hz": rate_hz, "start": start, "warm": warm, "floor": floor,
                "foothold_box": foothold_box, "params": pr}
    return Experiment("footstep", runs, metrics, PAPER["footstep"], settings, extra)


# ---- Sec. 4.6: loco-manipulation, rope pull with a static crawl gait ------------------------------------
def rope_pull(rate_hz: float = 20.0, start: str = "free", floor: bool = False, warm: float | None = 0.8,
              params: dict | None = None, robot: RobotDescription | None = None, progress=None,
              solver_options: dict | None = None, nlp3_options: dict | None = None,
              proposed: bool = True) -> Experiment:
    """pull_rope: baseline (NLP 1) and proposed (NLP 3) for the rope pulled while stepping backwards
    one foot at a time. Metrics: mean SUF while a foot is in the air vs with four feet down (after the
    grasp), the minimum of every step's dip and the checks."""
    robot = robot or load_robot()
    t = _task("pull_rope")
    pr = dict(params or {})
    pr["rate_hz"] = rate_hz
    pb = t.problem(robot, robot.q_standing, None, pr, "robust", start=start)
    steps = pb.task_params["steps"]
    grasp = min(tg.knot for tg in pb.ee_targets)
    if proposed:
        base, prop = baseline_and_proposed(robot, pb, floor=floor, warm=warm, progress=progress,
                                           solver_options=solver_options, nlp3_options=nlp3_options)
        runs = {"baseline": base, "proposed": prop}
    else:
        pb1 = copy.copy(pb)
        pb1.objective = "baseline"
        runs = {"baseline": _run(robot, "baseline", solve(pb1, options=solver_options, progress=None), None)}
    M = pb.n_intervals + 1
    in_swing = np.zeros(M, dtype=bool)
    for s in steps:
        in_swing[s["start"]:s["end"]] = True
    support = ~in_swing
    support[:grasp] = False
    metrics = {}
    for lab, r in runs.items():
        if r.suf is None:
            continue
        suf = r.suf_values
        dips = [float(suf[s["start"]:s["end"]].min()) for s in steps]
        m = {"suf_mean": float(suf[grasp:].mean()), "swing_mean": float(suf[in_swing].mean()),
             "support_mean": float(suf[support].mean()), "step_min": dips,
             "dips_below_support_mean": int(sum(d < suf[support].mean() for d in dips)),
             "swing_force": r.checks.get("swing_force"), "swing_min_height": r.checks.get("swing_min_height")}
        m["drop"] = m["support_mean"] - m["swing_mean"]
        metrics[lab] = m
    if "proposed" in runs and runs["proposed"].success:
        metrics["comparison"] = comparison_metrics(runs["baseline"].suf_values, runs["proposed"].suf_values)
    h = pb.h
    extra = {"steps": steps, "step_times": [[s["start"] * h, s["end"] * h, s["leg"]] for s in steps],
             "grasp_knot": grasp}
    settings = {"task": "pull_rope", "rate_hz": rate_hz, "start": start, "floor": floor, "warm": warm,
                "params": pr}
    return Experiment("rope_pull", runs, metrics, PAPER["rope_pull"], settings, extra)


# ---- Fig. 5: picking an object up from the floor, and the leg faults ------------------------------------------------
def pick_up(rate_hz: float = 20.0, robot: RobotDescription | None = None, progress=None,
            execute: bool = True) -> Experiment:
    """pick_up planned (NLP 1, start fixed at the standing robot, as the running system plans it; the object's weight
    a load at the gripper), its SUF with every leg and with each leg faulted (`leg_fault_profiles`: that leg's torques
    at their limits and its force on the friction cone's boundary), and the plan executed in the simulator (the
    object's measured rise while held)."""
    from roloma_planner.nlp.robustness import leg_fault_profiles

    robot = robot or load_robot()
    pb = _task("pick_up").problem(robot, robot.q_standing, None, {"rate_hz": rate_hz}, "baseline", start="fixed")
    _log(progress, f"pick_up: NLP 1, {pb.n_intervals} intervals")
    run = _run(robot, "baseline", solve(pb, progress=None), None)
    if not run.success:
        raise RuntimeError(f"the pick-up did not solve: {run.status}")
    _log(progress, "pick_up: leg faults (NLP 2 with each leg faulted)")
    faults = leg_fault_profiles(robot, run.trajectory)
    full = faults.full.suf
    metrics = {"full_mean": float(full.mean()), "full_min": float(full.min()), "weakest_leg": faults.weakest_leg,
               "legs": {leg: {"mean": float(r.suf.mean()), "min": float(r.suf.min()),
                              "decrease_pct": float(100.0 * (1.0 - r.suf.mean() / full.mean())),
                              # within the conic solver's relative accuracy (~1e-7 measured)
                              "never_above_full": bool(np.all(r.suf <= full * (1.0 + 1e-6)))}
                        for leg, r in faults.legs.items()}}
    if execute:
        from roloma_sim.execute import execute_trajectory

        _log(progress, "pick_up: executed in the simulator")
        m = execute_trajectory(run.trajectory, robot=robot)
        o = m["outcome"]
        metrics["executed"] = {"done": bool(o["done"]), "why_not": o["why_not"], "grasped": o.get("grasped"),
                               "fell": bool(m["fell"]), "lift_achieved_m": o.get("lift_achieved_m"),
                               "lift_planned_m": o.get("lift_planned_m"),
                               "ee_tracking_error_max_m": m["ee_tracking_error_max_m"]}
    extra = {"leg_suf": {leg: r.suf.tolist() for leg, r in faults.legs.items()}, "t": faults.full.t.tolist(),
             "grasp_knot": min(tg.knot for tg in pb.ee_targets)}
    settings = {"task": "pick_up", "rate_hz": rate_hz, "start": "fixed",
                "object_mass_kg": float(pb.task_params["object_mass"])}
    return Experiment("pick_up", {"baseline": run}, metrics, PAPER["pick_up"], settings, extra)


# ---- Sec. 4.1: the gate pushed open while standing on the ramp ------------------------------------------------------
def ramp_stance() -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) push_gate's station on the ramp (config/facility.yaml; the default layout's ramp)."""
    from roloma_sim.settings import FacilitySettings

    return FacilitySettings.load().station("push_gate")


def gate_on_ramp(rate_hz: float = 20.0, robot: RobotDescription | None = None, progress=None) -> Experiment:
    """push_gate as the running system plans it: the robot standing on the ramp (the simulator's start pose, teleop,
    settled), NLP 1 from its measured state on the simulator's terrain (friction pyramids on the ramp's normal) to
    the gate's motion-capture pose; its SUF profiles (the paper's and the exact); executed (the hinge's measured
    opening)."""
    from roloma_planner.requests import Pose
    from roloma_sim.execute import execute_trajectory
    from roloma_sim.simulator import Simulator

    robot = robot or load_robot()
    stance = ramp_stance()
    sim = Simulator(robot, mode="teleop", start_pose=stance)
    sim.run(3.0)
    q, _ = sim.robot_state()
    mp = sim.mocap(noise=False)["gate"]
    pb = _task("push_gate").problem(robot, q, Pose(np.asarray(mp.position), np.asarray(mp.quaternion)),
                                    {"rate_hz": rate_hz}, "baseline", start="fixed", terrain=sim.terrain)
    _log(progress, f"push_gate on the ramp: NLP 1, {pb.n_intervals} intervals")
    run = _run(robot, "baseline", solve(pb, progress=None), None)
    if not run.success:
        raise RuntimeError(f"the gate push did not solve: {run.status}")
    _log(progress, "push_gate: executed in the simulator")
    m = execute_trajectory(run.trajectory, sim=sim)
    o = m["outcome"]
    normal = sim.terrain.surface(stance[0], stance[1])[1]
    metrics = {"incline_deg": math.degrees(math.acos(normal[2])), "suf_mean": float(run.suf_values.mean()),
               "suf_min": float(run.suf_values.min()), "suf_exact_mean": float(run.exact_values.mean()),
               "suf_exact_min": float(run.exact_values.min()),
               "executed": {"done": bool(o["done"]), "why_not": o["why_not"], "grasped": o.get("grasped"),
                            "fell": bool(m["fell"]), "opened_deg": math.degrees(o.get("prop_motion_achieved_rad") or 0.0),
                            "planned_deg": float(pb.task_params["open_angle_deg"]),
                            "foot_slip_max_m": m["foot_slip_max_m"],
                            "ee_tracking_error_max_m": m["ee_tracking_error_max_m"]}}
    extra = {"grasp_knot": min(tg.knot for tg in pb.ee_targets)}
    settings = {"task": "push_gate", "rate_hz": rate_hz, "start": "fixed", "stance": list(stance)}
    return Experiment("gate_on_ramp", {"baseline": run}, metrics, PAPER["gate_on_ramp"], settings, extra)


def bucket_weights(rate_hz: float = 20.0, start_kg: float | None = None, step_kg: float = 1.0, max_trials: int = 8,
                   robot: RobotDescription | None = None, progress=None) -> Experiment:
    """Sec. 4.6's incremental-weight test, executed in the simulator: the rope pull planned (NLP 1, start fixed at
    the standing robot, as the running system plans it) for the task's bucket mass, then executed with the bucket
    `step_kg` heavier each trial until the lift fails (`roloma_sim.weight_test`).

    Beside the measured heaviest lift, what the plan predicts for the extra weight Δm g pulling along the rope
    (its direction at each mesh point of the pull, from the plan's rope load): the smallest exact capacity along the
    rope over the pull (`direction_sweep_max_force`), the PD-held robot's capacity along it (`pd_capacity`: a foot
    slips or lifts or a joint saturates), the paper's and the exact SUF (any direction), and the arm's compliance:
    the gripper's quasi-static give along the rope per newton at the final pose under the PD gains, which shortens
    the rise by as much (the heaviest lift it predicts starts from the first trial's measured rise)."""
    from roloma_planner.nlp.oracles import direction_sweep_max_force, mesh_point_inputs
    from roloma_planner.nlp.pd_response import pd_capacity, pd_response
    from roloma_sim.control.controller import ControllerConfig
    from roloma_sim.weight_test import run_weight_test

    robot = robot or load_robot()
    t = _task("pull_rope")
    pb = t.problem(robot, robot.q_standing, None, {"rate_hz": rate_hz}, "baseline", start="fixed")
    m0 = float(pb.task_params["bucket_mass"])
    _log(progress, f"weights: NLP 1 for a {m0:g} kg bucket, {pb.n_intervals} intervals")
    run = _run(robot, "baseline", solve(pb, progress=None), None)
    if not run.success:
        raise RuntimeError(f"the rope pull did not solve: {run.status}")
    traj = run.trajectory
    rows = run_weight_test(traj, m0 if start_kg is None else start_kg, step_kg, max_trials, robot=robot,
                           progress=progress)
    g = float(np.linalg.norm(robot.model.gravity.linear))
    ctrl = ControllerConfig.from_yaml(robot)
    load = np.asarray(traj.meta["ee_load_n"], dtype=float)
    pull = [k for k in range(traj.n_intervals) if np.linalg.norm(load[k]) > 0]
    along, pd_along, binds = [], [], []
    for k in pull:
        u = load[k] / np.linalg.norm(load[k])
        q, tau, lam, stance, normals, mu = mesh_point_inputs(robot, traj, k)
        along.append(direction_sweep_max_force(robot, q, tau, lam, stance, robot.ee_frame, u, normals, mu))
        c, why = pd_capacity(robot, q, tau, lam, stance, normals, mu, robot.ee_frame, u, ctrl.kp, ctrl.tau_max)
        pd_along.append(c)
        binds.append(why)
    kf = traj.n_intervals                                      # the final pose, rope along the last interval's load
    u = load[-1] / np.linalg.norm(load[-1])
    q, tau, lam, stance, normals, mu = mesh_point_inputs(robot, traj, kf)
    compliance = float(u @ pd_response(robot, q, lam, stance, robot.ee_frame, u, ctrl.kp).dframe)   # [m/N] along it
    spec_ratio = float(traj.meta["execution"]["min_lift_ratio"])
    planned = float(traj.meta["execution"]["expected_lift_m"])
    first = rows[0]
    lifted = [rw["mass_kg"] for rw in rows if rw["lifted"]]
    failed = next((rw for rw in rows if not rw["lifted"]), None)
    i_min = int(np.argmin(along))
    j_min = int(np.argmin(pd_along))
    window = slice(pull[0], pull[-1] + 2)
    paper_min, exact_min = float(run.suf_values[window].min()), float(run.exact_values[window].min())
    metrics = {
        "planned_mass_kg": m0, "planned_rise_m": planned, "min_rise_ratio": spec_ratio,
        "heaviest_lifted_kg": max(lifted) if lifted else None,
        "failed_kg": failed["mass_kg"] if failed else None, "failure": failed["failure"] if failed else None,
        "exact_along_rope_min_n": float(along[i_min]), "exact_along_rope_min_t_s": float(traj.t[pull[i_min]]),
        "pd_along_rope_min_n": float(pd_along[j_min]), "pd_along_rope_binding": binds[j_min],
        "pd_along_rope_min_t_s": float(traj.t[pull[j_min]]),
        "paper_suf_min_n": paper_min, "exact_suf_min_n": exact_min,
        "gripper_compliance_mm_per_n": 1e3 * compliance,
        "predicted_heaviest_kg": {
            "exact along the rope": m0 + float(along[i_min]) / g,
            "PD along the rope": m0 + float(pd_along[j_min]) / g,
            "paper's SUF": m0 + paper_min / g,
            "exact SUF": m0 + exact_min / g,
            "arm compliance": (first["mass_kg"] + ((first["lift_m"] or 0.0) - spec_ratio * planned) / (compliance * g)
                               if compliance > 0 else None)},
    }
    settings = {"task": "pull_rope", "rate_hz": rate_hz, "start": "fixed", "step_kg": step_kg,
                "max_trials": max_trials}
    return Experiment("bucket_weights", {"baseline": run}, metrics, PAPER["rope_pull"], settings, {"rows": rows})


# ---- beyond the paper: simulated pushes against both SUF predictions (its Fig. 11 analogue) ----------------
# The protocol: a force ramped up slowly at the gripper through the 400 Hz controller until the robot loses
# balance or contact. The gripper's deviation is reported, not a failure: it measures the PD gains.
PUSH_PROTOCOL = {"slip_threshold": 0.02, "lift_time": 0.02, "tilt_threshold_deg": 10.0, "saturation_time": 0.1,
                 "ee_threshold": None}
PUSH_RATES = {"final": 10.0, "mid": 40.0}        # [N/s]: quasi-static when held, within the motion at mid-motion


def push_directions_at(exact: ExactSufResult, k: int, n_others: int) -> list[tuple[str, np.ndarray]]:
    """The exact SUF's worst direction at mesh point k, its opposite and `n_others` of ±x, ±y, ±z, -x first
    (world)."""
    d = np.asarray(exact.direction[k], dtype=float)
    axes = [("+x", (1, 0, 0)), ("-x", (-1, 0, 0)), ("+y", (0, 1, 0)), ("-y", (0, -1, 0)), ("+z", (0, 0, 1)),
            ("-z", (0, 0, -1))]
    return [("exact worst", d), ("opposite", -d)] + [(n, np.asarray(a, float)) for n, a in axes[:n_others]]


def _push_metrics(failed: list[dict]) -> dict:
    """Measured against predicted for one plan's trials that ended in a failure."""
    worst = [r for r in failed if r["direction"] == "exact worst" and r["point"] == "final"]
    return {"final_worst_measured_n": worst[0]["measured_n"] if worst else None,
            "final_worst_over_exact": worst[0]["measured_n"] / worst[0]["exact_suf_n"] if worst else None,
            "final_worst_over_paper": worst[0]["measured_n"] / worst[0]["paper_suf_n"] if worst else None,
            "final_min_measured_n": min((r["measured_n"] for r in failed if r["point"] == "final"), default=None),
            "over_exact_along": [round(r["measured_n"] / r["exact_along_n"], 3) for r in failed
                                 if r["exact_along_n"] > 0],
            "over_pd_along": [round(r["measured_n"] / r["pd_along_n"], 3) for r in failed if r["pd_along_n"] > 0]}


def _push_changes(labels: list[str], metrics: dict, rows: list[dict]) -> dict:
    """'<task> <run> change': "<task> <run>" (run: proposed or exact-robust, the robust plans) against
    "<task> baseline" at the held final pose in each plan's exact worst direction [%] for the measured force,
    the exact and the paper's SUF: which prediction moves with it."""
    out = {}
    for label in labels:
        task, _, who = label.rpartition(" ")
        base, prop = metrics.get(f"{task} baseline"), metrics.get(label)
        if who not in ROBUST_RUNS.values() or not base or not prop or base["final_worst_measured_n"] is None \
                or prop["final_worst_measured_n"] is None:
            continue
        b, p = (next(r for r in rows if r["plan"] == lab and r["point"] == "final" and r["direction"] == "exact worst")
                for lab in (f"{task} baseline", label))
        out[f"{label} change"] = {key: 100.0 * (p[key] / b[key] - 1.0)
                                 for key in ("measured_n", "pd_along_n", "exact_suf_n", "paper_suf_n")}
    return out


def push_decision(plans: dict[str, Run], *, n_others: int = 4, robot: RobotDescription | None = None,
                  progress=None) -> Experiment:
    """Push every plan (label -> Run with its trajectory, paper and exact SUF) at its held final pose and at
    mid-motion, from the exact worst direction, its opposite and `n_others` axes. Each trial's measured
    capacity [N] stands beside the paper's SUF, the exact SUF, the exact capacity along the pushed direction
    (`oracles.direction_sweep_max_force`) and what the PD controller's own response holds along it
    (`pd_response.pd_capacity`, config/controller.yaml's gains) at the mesh point the push starts from
    (mid-motion: and the smallest exact SUF until the failure). Metrics: measured / prediction ratios per plan."""
    from roloma_planner.nlp.oracles import direction_sweep_max_force, mesh_point_inputs
    from roloma_planner.nlp.pd_response import pd_capacity
    from roloma_sim.control.controller import ControllerConfig
    from roloma_sim.push_test import run_push_test

    robot = robot or load_robot()
    ctrl = ControllerConfig.from_yaml(robot)
    rows, metrics = [], {}
    for label, run in plans.items():
        traj, exact, paper = run.trajectory, run.suf_exact, run.suf
        if traj is None or exact is None or paper is None:
            continue
        M = traj.t.shape[0]
        for point in ("final", "mid"):
            k = M - 1 if point == "final" else M // 2
            dirs = push_directions_at(exact, k, n_others if point == "final" else 0)
            start = traj.duration + 0.3 if point == "final" else float(traj.t[k] - traj.t[0])
            _log(progress, f"pushes: {label}, {point}, {len(dirs)} directions")
            rep = run_push_test(traj, directions=[d for _, d in dirs], push_start=start, rate=PUSH_RATES[point],
                                max_force=400.0, hold_after=40.0, robot=robot, **PUSH_PROTOCOL)
            q, tau, lam, stance, normals, mu = mesh_point_inputs(robot, traj, k)
            for (name, d), r in zip(dirs, rep["results"]):
                along = direction_sweep_max_force(robot, q, tau, lam, stance, robot.ee_frame, d, normals, mu)
                pd, binds = pd_capacity(robot, q, tau, lam, stance, normals, mu, robot.ee_frame, d, ctrl.kp,
                                        ctrl.tau_max)
                row = {"plan": label, "point": point, "t_s": float(traj.t[k] - traj.t[0]), "direction": name,
                       "unit": [round(float(x), 3) for x in d], "measured_n": r["survived_n"],
                       "failure": r["failure"], "detail": r["detail"], "ee_deviation_m": r["ee_deviation_m"],
                       "paper_suf_n": float(paper.suf[k]), "exact_suf_n": float(exact.suf[k]),
                       "exact_along_n": along, "pd_along_n": pd, "pd_binding": binds}
                if point == "mid" and r["failure_time_s"] is not None:
                    t_fail = traj.t[k] + r["failure_time_s"]
                    window = (traj.t >= traj.t[k]) & (traj.t <= t_fail)
                    row["exact_suf_window_min_n"] = float(exact.suf[window].min())
                    row["paper_suf_window_min_n"] = float(paper.suf[window].min())
                rows.append(row)
        metrics[label] = _push_metrics([r for r in rows if r["plan"] == label and r["failure"] != "none"])
    metrics.update(_push_changes(list(plans), metrics, rows))
    settings = {"protocol": PUSH_PROTOCOL, "rates_n_per_s": PUSH_RATES, "n_others": n_others,
                "plans": list(plans)}
    return Experiment("pushes", {}, metrics, {"source": "Sec. 5, Fig. 11 (pushes on the robot)"}, settings,
                      {"rows": rows})
