"""NLP 1 beside the peer a user would pick instead (Crocoddyl + mim-solvers' CSQP), same tasks, same start offsets,
same run, judged by the same independent checks.

Usage: roloma bench peers [--json] [--tasks turn_wheel pull_lever] [--rate-hz 25] [--runs 2] [--seed 0]
                          [--no-sim]

Per task and start offset (±5 cm, ±10° as `roloma bench nlp1`): roloma's NLP 1 (baseline objective, IPOPT) and the
same problem in Crocoddyl (`bench/peers/crocoddyl_peer.py`, run in .venv/peers; what it cannot express is listed
there: the end effector's axis constraints, the velocity limits and the base height box). Both results are judged by
- Pinocchio physics (`verify.check_trajectory`: equations of motion, stance drift, friction, torque limits),
- the end-effector path (position error at the task's knots; axis error),
- the SUF of the result (the paper's and the exact one),
- execution in the simulator (`roloma_sim.execute.execute_trajectory`: prop turned as planned, grasp, no fall).
Printed: time (solve only, and set-up), iterations, the checks, and ours/peer; one JSON line per task with today's
bench keys, `peer_mean_s`, `peer_iterations`, `ratio_ours_peer` and `calibration_s`.
"""
from __future__ import annotations

import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, description, positive_float, positive_int

PEER_PYTHON = Path(__file__).resolve().parents[1] / ".venv" / "peers" / "bin" / "python"
PEER_SCRIPT = Path(__file__).resolve().parent / "peers" / "crocoddyl_peer.py"
# CSQP settings: SQP steps until the KKT residual is below `tolerance` (at most max_iter), each QP (ADMM) to
# qp_eps_abs within max_qp_iters; Baumgarte gains of the contacts (`baumgarte_gains`; [0, 50] when measured); a state
# regularisation (without it the base drifts: stance drift 0.8 m, 200 iterations in 295 s, not converged); the
# end-effector positions as a penalty (ee_weight > 0; 0 makes them constraints). Measured at 25 Hz, from the
# standing pose (bench/peers/crocoddyl_peer.py run directly, 2 cores, load ~1.5):
#   EE as constraints, state weight 1e-3: not converged in 50-200 iterations (KKT 1.1-1.9, EE off 2-5 cm);
#   EE penalty 1e3, state weight 1e-3: not converged in 200 (KKT 1.2, constraints 2e-2, EE off 4 mm);
#   EE penalty 1e3, state weight 1e-2: not converged (146 iterations, KKT 4e-2, EE off 3 mm);
#   EE penalty 1e3, state weight 3e-2 (these): wheel converged in 166 iterations (KKT 1e-4, EE off 2.3 mm),
#   lever KKT 1.2e-3 after 200 (EE off 3.6 mm). So the peer's result solves a penalised problem, not NLP 1's
#   exact one: the checks report its end-effector error.
PEER_SETTINGS = {"tolerance": 1e-4, "max_iter": 300, "max_qp_iters": 200, "qp_eps_abs": 1e-4,
                 "state_weight": 3e-2, "ee_weight": 1e3}
PEER_TIMEOUT_S = 1800.0  # [s] one peer solve at most (wall time)
BAUMGARTE_KD = 50.0     # [1/s] the contacts' velocity gain (Crocoddyl's examples), at most 1/h: with semi-implicit Euler
                        # the contact velocity error is scaled by 1 - kd h per step, so kd h > 2 diverges. At 20 Hz the
                        # examples' 50 did (the first step's KKT residual was inf: CSQP stopped after 0 iterations)


def baumgarte_gains(h: float) -> list[float]:
    """[kp, kd] of the peer's contacts for a step of h [s]: no position gain, kd = min(BAUMGARTE_KD, 1/h)."""
    return [0.0, min(BAUMGARTE_KD, 1.0 / float(h))]


def peer_spec(robot, problem) -> dict:
    """The JSON problem of `crocoddyl_peer.py`: model source and limits by joint name, start, grid, targets."""
    sched = problem.schedule
    if not np.all(sched.stance()):
        raise ValueError("the peer benchmark covers tasks with all feet on the ground throughout")
    mus = {p.mu for p in sched.phases}
    if len(mus) != 1:
        raise ValueError("one friction coefficient expected")
    return {"urdf": str(robot.urdf_path), "weight": float(robot.weight), "h": float(problem.h),
            "n_intervals": int(problem.n_intervals), "q_start": np.asarray(problem.q_start, float).tolist(),
            "feet": list(robot.foot_frames), "ee_frame": problem.ee_frame or robot.ee_frame, "mu": float(mus.pop()),
            "tau_max": dict(zip(robot.joint_names, map(float, robot.tau_max))),
            "armature": dict(zip(robot.joint_names, map(float, robot.armature))),
            "q_limits": {j: [float(lo), float(hi)] for j, lo, hi in zip(robot.joint_names, robot.q_lower, robot.q_upper)},
            "ee_targets": [{"knot": t.knot, "position": np.asarray(t.position, float).tolist(), "pos_tol": t.pos_tol}
                           for t in problem.ee_targets if t.position is not None],
            "baumgarte": baumgarte_gains(problem.h), **PEER_SETTINGS}


def run_peer(spec: dict, workdir: str) -> dict:
    """Solve `spec` in the peer's venv; its npz as a dict. Raises RuntimeError with the peer's last line, or when it
    runs longer than PEER_TIMEOUT_S."""
    if not PEER_PYTHON.exists():
        raise RuntimeError(f"the peer's venv is missing ({PEER_PYTHON}): run `make install`")
    sp, out = os.path.join(workdir, "spec.json"), os.path.join(workdir, "peer.npz")
    with open(sp, "w") as f:
        json.dump(spec, f)
    # a clean environment: the ROS set-up of this process (LD_LIBRARY_PATH, AMENT_PREFIX_PATH, ...) points at the
    # project venv's libraries, which the peer's pinocchio must not load
    env = {k: os.environ[k] for k in ("PATH", "HOME", "TMPDIR") if k in os.environ}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    try:
        p = subprocess.run([str(PEER_PYTHON), str(PEER_SCRIPT), sp, out], capture_output=True, text=True, env=env,
                           timeout=PEER_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise RuntimeError(f"the peer did not finish within {PEER_TIMEOUT_S:g} s (stopped)") from None
    if p.returncode != 0:
        lines = (p.stderr or p.stdout or f"exit {p.returncode}").strip().splitlines()
        raise RuntimeError(f"the peer failed: {lines[-1] if lines else p.returncode}")
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def peer_trajectory(robot, template, peer: dict):
    """The peer's solution as a roloma Trajectory: torques from Pinocchio's joint order to robot.joint_names', the
    forces as solved (world, feet in robot order), the meta of roloma's own plan of the same problem (`template`)."""
    from roloma_planner.trajectory import Trajectory

    m = robot.model
    cols = [m.joints[m.getJointId(n)].idx_v - robot.n_base for n in robot.joint_names]
    meta = dict(template.meta)
    meta["solver"] = {"solver": "crocoddyl CSQP", "iterations": int(peer["iterations"]),
                      "solve_s": float(peer["solve_s"]), "success": bool(peer["converged"])}
    return Trajectory(template.t.copy(), np.asarray(peer["q"]), np.asarray(peer["v"]), np.asarray(peer["u"])[:, cols],
                      np.asarray(peer["forces"]), template.stance.copy(), meta)


def judge(robot, traj, sim: bool) -> dict:
    """The independent checks of one plan."""
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.nlp.robustness import suf_profile
    from roloma_planner.nlp.verify import check_trajectory

    chk = check_trajectory(robot, traj)
    out = {k: float(chk[k]) for k in ("eom_rel", "stance_drift", "friction_viol", "tau_viol", "ee_pos_err",
                                      "ee_angle_err", "v_viol") if k in chk}
    try:
        out["suf_mean"] = float(suf_profile(robot, traj).suf_mean)
        out["suf_exact_mean"] = float(exact_suf_profile(robot, traj).suf_mean)
    except ValueError as e:
        out["suf_error"] = str(e)
    if sim:
        from roloma_sim.execute import execute_trajectory

        res = execute_trajectory(traj, props=True, grasp=True)
        o = res["outcome"]
        out.update(sim_done=bool(o["done"]), sim_fell=bool(res["fell"]),
                   sim_prop_ratio=o.get("prop_motion_ratio"), sim_why_not="; ".join(o.get("why_not", [])))
    return out


def run(tasks, rate: float, runs: int, seed: int, sim: bool, quiet: bool) -> list[dict]:
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.transcription import solve
    from roloma_planner.tasks import get_task

    robot = load_robot()
    rng = np.random.default_rng(seed)
    offsets = [(rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), math.radians(rng.uniform(-10, 10)))
               for _ in range(runs)]
    rows = []
    with tempfile.TemporaryDirectory(prefix="roloma_bench_peers_") as tmp:
        for name in tasks:
            task = get_task(name)
            target = task.default_target(robot, robot.q_standing, task.resolve_params({}))
            from roloma_planner.requests import Pose
            import pinocchio as pin

            pose = Pose(target.translation, pin.Quaternion(target.rotation).coeffs())
            recs = []
            for x, y, yaw in offsets:
                pb = task.problem(robot, robot.standing(x, y, yaw), pose, {"rate_hz": rate}, "baseline")
                ours = solve(pb, progress=None)
                spec = peer_spec(robot, pb)
                try:
                    peer = run_peer(spec, tmp)
                    ptraj = peer_trajectory(robot, ours.trajectory, peer)
                    pj = judge(robot, ptraj, sim)
                except (RuntimeError, ValueError) as e:
                    peer, pj = {"solve_s": math.nan, "iterations": 0, "converged": False, "build_s": math.nan}, \
                        {"error": str(e)}
                oj = judge(robot, ours.trajectory, sim)
                rec = {"offset": [x, y, math.degrees(yaw)], "ours_s": ours.solve_time_s, "ours_it": ours.iterations,
                       "ours_ok": ours.success, "ours_build_s": ours.stats["build_s"], "ours": oj,
                       "peer_s": float(peer["solve_s"]), "peer_it": int(peer["iterations"]),
                       "peer_ok": bool(peer["converged"]), "peer_build_s": float(peer["build_s"]), "peer": pj}
                recs.append(rec)
                if not quiet:
                    _print_record(name, rec)
            rows.append(_row(name, rate, runs, recs))
    return rows


def _print_record(name: str, r: dict) -> None:
    def checks(j):
        if "error" in j:
            return j["error"]
        s = (f"EoM {j['eom_rel']:.1e}, drift {j['stance_drift'] * 1e3:.2f} mm, friction {j['friction_viol']:.1e}, "
             f"torque {j['tau_viol']:+.1f}, EE {j['ee_pos_err'] * 1e3:.2f} mm / {math.degrees(j['ee_angle_err']):.1f} deg, "
             f"SUF {j.get('suf_mean', math.nan):.1f} / exact {j.get('suf_exact_mean', math.nan):.1f} N")
        if "sim_done" in j:
            s += f", sim {'done' if j['sim_done'] else 'NOT done (' + j['sim_why_not'] + ')'}"
        return s
    x, y, yaw = r["offset"]
    print(f"  {name} ({x:+.3f} m, {y:+.3f} m, {yaw:+.1f} deg)\n"
          f"    ours: {r['ours_s']:.2f} s, {r['ours_it']} it ({'ok' if r['ours_ok'] else 'failed'}); {checks(r['ours'])}\n"
          f"    peer: {r['peer_s']:.2f} s, {r['peer_it']} it ({'converged' if r['peer_ok'] else 'not converged'}); "
          f"{checks(r['peer'])}", flush=True)


def _row(name: str, rate: float, runs: int, recs: list[dict]) -> dict:
    ours = [r["ours_s"] for r in recs]
    peer = [r["peer_s"] for r in recs if not math.isnan(r["peer_s"])]
    mean = statistics.mean(ours)
    pmean = statistics.mean(peer) if peer else math.nan
    return {"problem": "nlp1", "task": name, "rate_hz": rate, "runs": runs, "mean_s": mean,
            "median_s": statistics.median(ours), "iterations": statistics.median([r["ours_it"] for r in recs]),
            "solved": sum(r["ours_ok"] for r in recs),
            "peer": "crocoddyl 3.2.1 + mim-solvers 0.3.0 CSQP", "peer_mean_s": pmean,
            "peer_median_s": statistics.median(peer) if peer else math.nan,
            "peer_iterations": statistics.median([r["peer_it"] for r in recs]),
            "peer_converged": sum(r["peer_ok"] for r in recs), "ratio_ours_peer": mean / pmean if peer else math.nan,
            "records": recs}


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench peers", description=description(__doc__))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--tasks", nargs="+", default=["turn_wheel", "pull_lever"])
    ap.add_argument("--rate-hz", type=positive_float, default=25.0)
    ap.add_argument("--runs", type=positive_int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-sim", action="store_true", help="skip the execution in the simulator")
    args = ap.parse_args(argv)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    rows = run(args.tasks, args.rate_hz, max(1, args.runs), args.seed, not args.no_sim, args.json)
    if args.json:
        for r in rows:
            emit(r)
        return 0
    print(f"\nNLP 1 (roloma, IPOPT) vs Crocoddyl CSQP, {args.rate_hz:g} Hz, {args.runs} start offsets per task")
    print(f"{'task':>11} | {'ours mean':>9} {'iter':>5} | {'peer mean':>9} {'iter':>5} {'conv':>5} | ours/peer")
    for r in rows:
        print(f"{r['task']:>11} | {r['mean_s']:9.2f} {r['iterations']:5.0f} | {r['peer_mean_s']:9.2f} "
              f"{r['peer_iterations']:5.0f} {r['peer_converged']:>2}/{r['runs']:<2} | {r['ratio_ours_peer']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
