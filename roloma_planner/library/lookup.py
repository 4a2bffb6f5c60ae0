"""Using the library online: the entry nearest to a request's robot-to-target pose, re-anchored to the robot's
actual start and checked, or used to warm-start the solve.

The relative pose of a request is its target in the start base's planar frame (`build.relative_pose`); an
entry is a match when that pose and the start joint angles agree within config/library.yaml's `serve`
tolerances. Re-anchoring moves the whole plan by the planar rigid motion (yaw about z and a horizontal shift)
from the entry's start base to the request's: joint angles, torques and base-frame velocities are unchanged,
world-frame positions, forces and directions are moved (the dynamics do not change under it: gravity is
along z and the ground is flat).
"""
from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field

import numpy as np

from roloma_planner.library.build import relative_pose, task_target
from roloma_planner.library.settings import Serve, load_library_settings
from roloma_planner.library.store import Entry, Library
from roloma_planner.model.geometry import planar_yaw, rot_z
from roloma_planner.trajectory import Trajectory

# a served plan must pass the same Pinocchio checks a fresh plan is judged by (roloma_planner.nlp.verify)
CHECK_LIMITS = {"eom_rel": 1e-3, "stance_drift": 1e-3, "friction_viol": 1e-3, "tau_viol": 1e-3}


@dataclass
class Served:
    """How a request was answered: source "library" (an entry, re-anchored), "warm start" or "cold solve"."""

    source: str
    trajectory: Trajectory | None
    entry: Entry | None                       # the nearest entry (the one served or the warm start)
    distance: dict = field(default_factory=dict)   # position [m], yaw [deg], joints [rad] to the nearest
    checks: dict = field(default_factory=dict)
    lookup_s: float = 0.0                      # [s] finding, re-anchoring and checking
    result: object = None                      # the SolveResult (served: success, stats["source"] "library")
    why_not_served: str = ""


def reanchor(traj: Trajectory, q_from: np.ndarray, q_to: np.ndarray) -> Trajectory:
    """`traj` moved by the planar motion taking the base pose of `q_from` (25) onto that of `q_to` (yaw and xy;
    heights unchanged): every world-frame quantity of the arrays and the meta data."""
    import pinocchio as pin

    yaw_from = planar_yaw(pin.Quaternion(np.asarray(q_from[3:7], float)).toRotationMatrix())
    yaw_to = planar_yaw(pin.Quaternion(np.asarray(q_to[3:7], float)).toRotationMatrix())
    R = rot_z(yaw_to - yaw_from)
    p_from = np.array([q_from[0], q_from[1], 0.0])
    p_to = np.array([q_to[0], q_to[1], 0.0])

    def point(p):
        return (R @ (np.asarray(p, float) - p_from) + p_to).tolist()

    def vector(v):
        return (R @ np.asarray(v, float)).tolist()

    q = traj.q.copy()
    q[:, :3] = (R @ (traj.q[:, :3] - p_from).T).T + p_to
    qr = pin.Quaternion(R)
    for k in range(q.shape[0]):
        q[k, 3:7] = (qr * pin.Quaternion(q[k, 3:7])).normalized().coeffs()
    lam = np.einsum("ij,nfj->nfi", R, traj.lam)
    meta = copy.deepcopy(traj.meta)
    for ph in meta.get("stance_phases", []):
        for key in ("foothold", "given_foothold"):
            if ph.get(key) is not None:
                ph[key] = point(ph[key])
        if ph.get("normal") is not None:
            ph["normal"] = vector(ph["normal"])
    for tg in meta.get("ee_targets", []):
        if tg.get("position") is not None:
            tg["position"] = point(tg["position"])
        if tg.get("direction") is not None:
            tg["direction"] = vector(tg["direction"])
    tp = meta.get("task_params", {})
    if tp.get("target_position") is not None:
        tp["target_position"] = point(tp["target_position"])
    if tp.get("target_rotation") is not None:
        tp["target_rotation"] = (R @ np.asarray(tp["target_rotation"], float)).tolist()
    meta["reanchored"] = {"yaw_rad": yaw_to - yaw_from, "shift_m": (p_to - R @ p_from).tolist()}
    return Trajectory(traj.t.copy(), q, traj.v.copy(), traj.tau.copy(), lam, traj.stance.copy(), meta)


def nearest(lib: Library, task: str, objective: str, params: dict, q_start: np.ndarray,
            target) -> tuple[Entry | None, dict]:
    """The successful entry of (task, objective, params) whose relative pose is nearest the request's (start q,
    target `requests.Pose`; distance: position [m] + yaw [rad] x 0.3 m), with the distances."""
    import json

    rel = np.array(relative_pose(q_start, target))
    want = json.dumps(params, sort_keys=True)
    best, best_d, dist = None, math.inf, {}
    for e in lib.entries(task, objective, success=True):
        if e.relative is None or json.dumps(e.params, sort_keys=True) != want:
            continue
        dp = float(np.hypot(*(np.array(e.relative[:2]) - rel[:2])))
        dyaw = abs(math.remainder(math.radians(e.relative[2] - rel[2]), 2 * math.pi))
        d = dp + 0.3 * dyaw
        if d < best_d:
            best, best_d, dist = e, d, {"position_m": dp, "yaw_deg": math.degrees(dyaw)}
    return best, dist


def serve(lib: Library, task: str, q_start: np.ndarray, target=None, params: dict | None = None,
          objective: str | None = None, robot=None, settings: Serve | None = None, progress=None,
          solver_options: dict | None = None) -> Served:
    """Answer a planning request from the library when an entry matches, else plan warm-started from the nearest
    entry (when `serve.warm_start`) or cold. target: a `requests.Pose` (world) or None (the task's default
    relative to the start). Raises PlanningError for a request that cannot be posed, as `planner.plan` does."""
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.transcription import SolveResult
    from roloma_planner.nlp.verify import check_trajectory
    from roloma_planner.planner import plan

    t0 = time.perf_counter()
    robot = robot or load_robot()
    cfg = load_library_settings()
    settings = settings or cfg.serve
    objective = objective or cfg.objective
    params = cfg.plan_params(params)
    q_start = np.asarray(q_start, dtype=float)
    target = target if target is not None else task_target(task, params, robot, q_start)
    entry, dist = nearest(lib, task, objective, params, q_start, target)
    why = "the library has no entry for this task, objective and parameters" if entry is None else ""
    moved = None
    if entry is not None:
        lib_traj = lib.trajectory(entry.id)
        dist["joints_rad"] = float(np.max(np.abs(lib_traj.q[0, 7:] - q_start[7:])))
        moved = reanchor(lib_traj, lib_traj.q[0], q_start)
        close = (dist["position_m"] <= settings.position_m and dist["yaw_deg"] <= settings.yaw_deg
                 and dist["joints_rad"] <= settings.joints_rad)
        if close:
            checks = check_trajectory(robot, moved)
            bad = [f"{k} {checks[k]:.2e} > {lim:g}" for k, lim in CHECK_LIMITS.items() if checks[k] > lim]
            if checks["ee_pos_err"] > settings.position_m:
                bad.append(f"ee_pos_err {checks['ee_pos_err']:.4f} m > {settings.position_m:g} m")
            if not bad:
                moved.meta["checks"] = checks
                moved.meta["library"] = {**moved.meta.get("library", {}), "served": True, "entry_id": entry.id,
                                         "distance": dist}
                lookup_s = time.perf_counter() - t0
                result = SolveResult(True, "served from the library", "", moved, 0, lookup_s,
                                     {"source": "library", "library_entry": entry.id, "distance": dist})
                return Served("library", moved, entry, dist, checks, lookup_s, result)
            why = "the re-anchored entry fails its checks: " + ", ".join(bad)
        else:
            why = (f"the nearest entry is {dist['position_m'] * 100:.1f} cm, {dist['yaw_deg']:.1f} deg and "
                   f"{dist['joints_rad']:.3f} rad (joints) away")
    lookup_s = time.perf_counter() - t0
    warm = moved if (moved is not None and settings.warm_start) else None
    res = plan(task, q_start=q_start, target=target, params=params, objective=objective, robot=robot,
               progress=progress, guess=warm, suf_floor=warm is None, solver_options=solver_options)
    source = "warm start" if warm is not None else "cold solve"
    res.stats["source"] = source
    return Served(source, res.trajectory, entry, dist, {}, lookup_s, res, why)
