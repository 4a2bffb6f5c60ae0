"""NLP 1 on the valve task (turn_wheel, 4 s) at 50 and 100 Hz from random base poses, beside the
paper's Table 1 (solve time, iterations) and Table 2 (problem size).

Usage: roloma bench nlp1 [--json] [--rates 50 100] [--runs 5] [--seed 0] [--solver ipopt] [--no-peer]

Each run moves the robot's start pose by a random translation (±5 cm in x and y) and yaw (±10°)
relative to the wheel, which stays at its nominal pose. Solve time is the wall time of the solver
call (kernels are compiled once and cached; problem set-up is reported separately as build_s).
In the same run, the peer a user would pick instead (Crocoddyl + mim-solvers' CSQP, `bench/bench_peers.py`,
in its own venv) solves the same problem from the same start: `peer_mean_s`, `peer_iterations`, `peer_converged`,
`ratio_ours_peer`; every JSON line also carries `calibration_s` (bench/calibration.py).
"""
from __future__ import annotations

import math
import statistics

import numpy as np

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, description, positive_float, positive_int

PAPER = {  # Ferrolho et al. 2023, Table 1 (Apple M1, Knitro) and Table 2 (100 Hz)
    50.0: {"mean_s": 1.69, "iterations": 42},
    100.0: {"mean_s": 7.5, "iterations": 84, "n_vars": 32448, "n_constraints": 8000 + 25218, "jac_nnz": 548538},
}


def valve_setup(runs: int, seed: int):
    """(robot, task, wheel target Pose, base offsets [(x, y, yaw)]) of the valve benchmarks: the wheel at
    its nominal pose, the robot moved by ±5 cm in x and y and ±10° in yaw (shared with bench_nlp3)."""
    import pinocchio as pin

    from roloma_planner.model.robot import load_robot
    from roloma_planner.tasks import get_task
    from roloma_planner.requests import Pose

    robot = load_robot()
    task = get_task("turn_wheel")
    wheel = task.default_target(robot, robot.q_standing, task.resolve_params({}))
    target = Pose(wheel.translation, pin.Quaternion(wheel.rotation).coeffs())
    rng = np.random.default_rng(seed)
    offsets = [(rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05), math.radians(rng.uniform(-10, 10)))
               for _ in range(runs)]
    return robot, task, target, offsets


def _peer(robot, pb, tmp: str) -> dict:
    """The peer's solve of the same problem: {solve_s, iterations, converged} (NaN / error text if it cannot run)."""
    from bench.bench_peers import peer_spec, run_peer

    try:
        p = run_peer(peer_spec(robot, pb), tmp)
        return {"solve_s": float(p["solve_s"]), "iterations": int(p["iterations"]), "converged": bool(p["converged"])}
    except (RuntimeError, ValueError) as e:
        return {"solve_s": math.nan, "iterations": 0, "converged": False, "error": str(e)}


def run(rates, runs, seed, solver=None, options=None, quiet=False, peer: bool = True):
    import tempfile

    from roloma_planner.nlp.transcription import solve

    robot, task, target, offsets = valve_setup(runs, seed)
    rows = []
    with tempfile.TemporaryDirectory(prefix="roloma_bench_nlp1_") as tmp:
        for rate in rates:
            times, iters, builds, ok, peers = [], [], [], 0, []
            res = None
            for (x, y, yaw) in offsets:
                pb = task.problem(robot, robot.standing(x, y, yaw), target, {"rate_hz": rate}, "baseline")
                res = solve(pb, solver=solver, options=options, progress=None)
                ok += res.success
                times.append(res.solve_time_s)
                iters.append(res.iterations)
                builds.append(res.stats["build_s"])
                if peer:
                    peers.append(_peer(robot, pb, tmp))
                if not quiet:
                    print(f"  {rate:5.0f} Hz  offset ({x:+.3f} m, {y:+.3f} m, {math.degrees(yaw):+5.1f} deg): "
                          f"{res.status}, {res.iterations} it, {res.solve_time_s:.2f} s"
                          + (f"; peer {peers[-1]['solve_s']:.2f} s, {peers[-1]['iterations']} it"
                             f"{'' if peers[-1]['converged'] else ' (not converged)'}" if peer else ""), flush=True)
            st = res.stats
            row = {"problem": "nlp1", "task": "turn_wheel", "rate_hz": rate, "solver": st["solver"],
                   "n_vars": st["n_vars"], "n_constraints": st["n_constraints"], "jac_nnz": st["jac_nnz"],
                   "hess_nnz": st["hess_nnz"], "runs": runs, "solved": ok,
                   "mean_s": statistics.mean(times), "median_s": statistics.median(times),
                   "iterations": statistics.median(iters), "mean_iterations": statistics.mean(iters),
                   "build_s": statistics.median(builds), "paper": PAPER.get(rate, {})}
            if peer:
                pt = [p["solve_s"] for p in peers if not math.isnan(p["solve_s"])]
                done = [p["solve_s"] for p in peers if p["converged"]]
                row.update(peer="crocoddyl 3.2.1 + mim-solvers 0.3.0 CSQP",
                           peer_mean_s=statistics.mean(pt) if pt else math.nan,
                           peer_iterations=statistics.median([p["iterations"] for p in peers]),
                           peer_converged=sum(p["converged"] for p in peers),
                           # a time is compared only where the peer converged: a stop at 0 iterations is no solve
                           ratio_ours_peer=row["mean_s"] / statistics.mean(done) if done else math.nan,
                           peer_errors=sorted({p["error"] for p in peers if "error" in p}))
            rows.append(row)
    return rows


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench nlp1", description=description(__doc__))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--rates", type=positive_float, nargs="+", default=[50.0, 100.0])
    ap.add_argument("--runs", type=positive_int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--solver", default=None)
    ap.add_argument("--no-peer", action="store_true", help="skip the Crocoddyl peer (only our solver)")
    args = ap.parse_args(argv)
    rows = run(args.rates, args.runs, args.seed, args.solver, quiet=args.json, peer=not args.no_peer)
    if args.json:
        for r in rows:
            emit(r)
        return 0
    print(f"\n{'rate':>6} {'vars':>7} {'constr':>7} {'jac nnz':>8} {'mean s':>7} {'median s':>8} {'iter':>5} "
          f"{'solved':>6} | peer: {'s':>6} {'iter':>4} {'ours/peer':>9} | paper: {'s':>5} {'iter':>4} {'vars':>6} "
          f"{'jac nnz':>8}")
    for r in rows:
        p = r["paper"]
        print(f"{r['rate_hz']:6.0f} {r['n_vars']:7d} {r['n_constraints']:7d} {r['jac_nnz']:8d} {r['mean_s']:7.2f} "
              f"{r['median_s']:8.2f} {r['iterations']:5.0f} {r['solved']:>3}/{r['runs']:<2} | "
              f"{r.get('peer_mean_s', math.nan):12.2f} {r.get('peer_iterations', 0):4.0f} "
              f"{r.get('ratio_ours_peer', math.nan):9.2f} | "
              f"{p.get('mean_s', float('nan')):12.2f} {p.get('iterations', 0):4d} {p.get('n_vars', 0):6d} "
              f"{p.get('jac_nnz', 0):8d}")
    for r in rows:
        for e in r.get("peer_errors", []):
            print(f"peer at {r['rate_hz']:g} Hz: {e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
