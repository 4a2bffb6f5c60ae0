"""NLP Problem 2 (SUF analysis of a given trajectory) on the valve task, beside the paper's Tables 1–2.

Usage: python -m bench.bench_nlp2 [--json] [--rates 50 100] [--repeat 5] [--nlp-repeat 3] [--no-nlp]
       roloma bench nlp2 [--json] [-- --rates 50 ...]

For each rate the turn_wheel trajectory (4 s, NLP 1 baseline) is planned once and cached in
`<cache_dir>/bench/turn_wheel_<rate>hz_<hash>.npz`, the hash covering the planner sources and the
configuration (`--replan` plans again). Then it times
- `nlp2_conic`: `robustness.suf_profile` (one SOCP per mesh point, Clarabel, chunks of 8 points;
  time = Jacobians + problem build + solve, mean/median over --repeat runs after one warm-up);
- `nlp2_ipopt`: `robustness.suf_profile_nlp`, the paper's formulation as one NLP (CasADi + IPOPT, exact
  Hessian; time = build + solve);
- `exact_suf`: `exact_suf.exact_suf_profile`, the exact SUF (no linear-response bound: support LPs with
  HiGHS and a convex hull per mesh point; time = Jacobians + build + LPs), beside the paper's value.
Paper (Knitro, L-BFGS, Apple M1, single thread): NLP 2 took 12.40 s at 50 Hz and 23.7 s at 100 Hz, with
14,800 variables, 7,200 nonlinear equalities, 22,400 nonlinear inequalities and 237,600 Jacobian
non-zeros at 100 Hz (Table 2).
`--json` prints one JSON object per line: problem, rate_hz, n_vars, n_constraints, jac_nnz (for the
conic problem: non-zeros of its constraint matrix A), mean_s, median_s, iterations, paper_s, speedup, ...
"""
from __future__ import annotations

import statistics
import sys
import time

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, description, positive_float, positive_int

PAPER_TIME_S = {50: 12.40, 100: 23.7}
PAPER_ITERS = {50: 590, 100: 73}
PAPER_TABLE2_100HZ = {"n_vars": 14800, "n_eq": 7200, "n_ineq": 22400, "jac_nnz": 237600}


def _planner_hash() -> str:
    """Short hash of what the planned trajectory depends on (planner sources and configuration), so
    the shared cache never hands back a trajectory of an older planner."""
    import hashlib

    from roloma_planner.config import config_dir, repo_root

    h = hashlib.sha256()
    pkg = repo_root() / "roloma_planner"
    files = sorted([pkg / "nlp" / "transcription.py", pkg / "nlp" / "layout.py", pkg / "planner.py",
                    *(pkg / "model").glob("*.py"), *(pkg / "tasks").glob("*.py"), *config_dir().glob("*.yaml")])
    for f in files:
        if f.is_file():
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:10]


def _trajectory(rate: float, replan: bool, log):
    from roloma_planner.config import cache_dir
    from roloma_planner.planner import plan
    from roloma_planner.trajectory import Trajectory

    path = cache_dir() / "bench" / f"turn_wheel_{rate:g}hz_{_planner_hash()}.npz"
    if path.is_file() and not replan:
        try:
            traj = Trajectory.load(path)
            if abs(float(traj.meta.get("rate_hz", rate)) - rate) < 1e-9:
                return traj, path, False
        except ValueError:
            pass
    log(f"planning turn_wheel at {rate:g} Hz (cached afterwards in {path}) ...")
    t0 = time.perf_counter()
    res = plan("turn_wheel", params={"rate_hz": rate}, progress=None)
    if not res.success or res.trajectory is None:
        raise RuntimeError(f"planning turn_wheel at {rate:g} Hz failed: {res.reason or res.status}")
    log(f"planned in {time.perf_counter() - t0:.1f} s")
    res.trajectory.save(path)
    return res.trajectory, path, True


def _time(fun, repeat: int, warmup: bool = True):
    """Wall-clock and CPU (process) times of `repeat` calls, after one untimed warm-up call."""
    if warmup:
        fun()
    times, cpu, last = [], [], None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        last = fun()
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return times, cpu, last


def _exact_row(robot, traj, rate: float, paper, repeat: int) -> dict:
    """Time `exact_suf_profile` on `traj` beside the paper's conic SUF `paper` (its result)."""
    import numpy as np

    from roloma_planner.nlp.exact_suf import exact_suf_profile

    times, cpu, ex = _time(lambda: exact_suf_profile(robot, traj), repeat)
    ratio = paper.suf / np.maximum(ex.suf, 1e-9)
    conic = paper.solve_s
    return {"problem": "exact_suf", "rate_hz": rate, "n_points": int(ex.suf.size), "n_vars": "-",
            "n_constraints": "-", "jac_nnz": "-", "mean_s": statistics.mean(times),
            "median_s": statistics.median(times), "min_s": min(times), "cpu_median_s": statistics.median(cpu),
            "runs": len(times), "lps_per_point": float(ex.lps.mean()), "suf_mean": ex.suf_mean,
            "suf_min": ex.suf_min, "paper_suf_mean": paper.suf_mean, "ratio_min": float(ratio.min()),
            "ratio_mean": float(ratio.mean()), "jacobians_s": ex.timings["jacobians_s"],
            "build_s": ex.timings["build_s"], "solver_s": ex.timings["solve_s"], "conic_mean_s": conic,
            "paper_s": None, "paper_iterations": None, "speedup": None, "speedup_cpu": None}


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench nlp2", description=description(__doc__))
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--rates", type=positive_float, nargs="+", default=[50.0, 100.0])
    ap.add_argument("--repeat", type=positive_int, default=7, help="timed runs of the conic SUF (>= 5 recommended)")
    ap.add_argument("--nlp-repeat", type=positive_int, default=3, help="timed runs of the IPOPT NLP")
    ap.add_argument("--no-nlp", action="store_true", help="skip the IPOPT formulation")
    ap.add_argument("--replan", action="store_true", help="plan the trajectories again (refresh the cache)")
    argv = list(sys.argv[1:] if argv is None else argv)
    args = ap.parse_args([a for a in argv if a != "--"])     # `roloma bench nlp2 -- --rates 50` passes "--"

    def log(msg):
        print(f"[bench nlp2] {msg}", file=sys.stderr if args.json else sys.stdout, flush=True)

    import numpy as np

    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.robustness import suf_profile, suf_profile_nlp

    robot = load_robot()
    rows = []
    for rate in args.rates:
        try:
            traj, path, planned = _trajectory(rate, args.replan, log)
        except RuntimeError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        M = traj.t.shape[0]
        r_key = int(round(rate))
        paper = PAPER_TIME_S.get(r_key)
        times, cpu, res = _time(lambda: suf_profile(robot, traj), max(1, args.repeat))
        row = {"problem": "nlp2_conic", "rate_hz": rate, "n_points": M, "n_vars": res.stats["n_vars"],
               "n_constraints": res.stats["n_constraints"], "n_equalities": res.stats["n_equalities"],
               "n_cones": res.stats["n_cones"], "n_linear": res.stats["n_linear"], "jac_nnz": res.stats["nnz"],
               "mean_s": statistics.mean(times), "median_s": statistics.median(times), "min_s": min(times),
               "cpu_median_s": statistics.median(cpu), "runs": len(times), "iterations": res.stats["iterations"],
               "n_problems": res.stats["n_problems"], "chunk": res.stats["chunk"],
               "iterations_per_problem": res.stats["iterations_per_problem"],
               "solver_s": res.timings["solve_s"], "jacobians_s": res.timings["jacobians_s"],
               "build_s": res.timings["build_s"], "suf_min": res.suf_min, "suf_mean": res.suf_mean,
               "paper_s": paper, "paper_iterations": PAPER_ITERS.get(r_key),
               "speedup": (paper / statistics.mean(times)) if paper else None,
               "speedup_cpu": (paper / statistics.median(cpu)) if paper else None, "trajectory": str(path)}
        rows.append(row)
        if args.json:
            emit(row)
        rows.append(_exact_row(robot, traj, rate, res, max(1, args.repeat)))
        if args.json:
            emit(rows[-1])
        if not args.no_nlp:
            ntimes, ncpu, nres = _time(lambda: suf_profile_nlp(robot, traj), max(1, args.nlp_repeat),
                                       warmup=False)
            rel = float(np.max(np.abs(nres.suf - res.suf) / np.maximum(np.abs(res.suf), 1e-9)))
            nrow = {"problem": "nlp2_ipopt", "rate_hz": rate, "n_points": M, "n_vars": nres.stats["n_vars"],
                    "n_constraints": nres.stats["n_constraints"], "n_eq": nres.stats["n_eq"],
                    "n_ineq": nres.stats["n_ineq"], "n_ineq_nonlinear": nres.stats["n_ineq_nonlinear"],
                    "jac_nnz": nres.stats["jac_nnz"], "mean_s": statistics.mean(ntimes),
                    "median_s": statistics.median(ntimes), "min_s": min(ntimes),
                    "cpu_median_s": statistics.median(ncpu), "runs": len(ntimes),
                    "iterations": nres.stats["iterations"], "solver_s": nres.timings["solve_s"],
                    "build_s": nres.timings["build_s"], "return_status": nres.stats["return_status"],
                    "max_rel_diff_vs_conic": rel, "paper_s": paper, "paper_iterations": PAPER_ITERS.get(r_key),
                    "speedup": (paper / statistics.mean(ntimes)) if paper else None,
                    "speedup_cpu": (paper / statistics.median(ncpu)) if paper else None}
            rows.append(nrow)
            if args.json:
                emit(nrow)
    if args.json:
        return 0

    def fmt(v, spec):
        return "-" if v is None else format(v, spec)

    print()
    print("NLP Problem 2 (SUF of a given trajectory), valve task turn_wheel, 4 s")
    print(f"{'rate':>5} {'problem':<11} {'points':>6} {'vars':>7} {'constr':>7} {'nnz':>8} {'mean s':>7} "
          f"{'median s':>8} {'cpu s':>6} {'iters':>10} | {'paper s':>7} {'(iters)':>7} {'speed-up':>9} {'(cpu)':>7}")
    for r in rows:
        if r["problem"] == "nlp2_conic":
            it = f"{r['iterations_per_problem']:.1f}/SOCP"
        elif r["problem"] == "exact_suf":
            it = f"{r['lps_per_point']:.1f} LP/pt"
        else:
            it = f"{r['iterations']}"
        print(f"{r['rate_hz']:>5g} {r['problem']:<11} {r['n_points']:>6} {r['n_vars']:>7} {r['n_constraints']:>7} "
              f"{r['jac_nnz']:>8} {r['mean_s']:>7.3f} {r['median_s']:>8.3f} {r['cpu_median_s']:>6.3f} {it:>10} | "
              f"{fmt(r['paper_s'], '7.2f')} {fmt(r['paper_iterations'], '>7')} "
              f"{fmt(r['speedup'], '8.1f')}x {fmt(r['speedup_cpu'], '6.0f')}x")
    print("speed-up = paper time / our mean wall time, (cpu) = paper time / our median process CPU time "
          "(single thread; on a shared machine the wall time includes waiting for a core)")
    p = PAPER_TABLE2_100HZ
    print()
    print(f"Paper Table 2 (100 Hz, 401 knots): {p['n_vars']:,} variables, {p['n_eq']:,} nonlinear equalities, "
          f"{p['n_ineq']:,} nonlinear inequalities, {p['jac_nnz']:,} Jacobian non-zeros.")
    for r in rows:
        if r["problem"] == "exact_suf":
            print(f"Exact SUF at {r['rate_hz']:g} Hz: mean {r['suf_mean']:.2f} N (the paper's {r['paper_suf_mean']:.2f} N, "
                  f"ratio min {r['ratio_min']:.3f}, mean {r['ratio_mean']:.3f}); {r['lps_per_point']:.1f} LPs per mesh "
                  f"point; time split: Jacobians {r['jacobians_s']:.3f} s, build {r['build_s']:.3f} s, "
                  f"LPs + hulls {r['solver_s']:.3f} s; {r['mean_s'] / r['conic_mean_s']:.1f}x the conic SUF's time.")
        elif r["problem"] == "nlp2_ipopt":
            print(f"Ours, IPOPT NLP at {r['rate_hz']:g} Hz: {r['n_vars']:,} variables, {r['n_eq']:,} equalities "
                  f"(linear: the trajectory is given), {r['n_ineq']:,} inequalities ({r['n_ineq_nonlinear']:,} "
                  f"squared cones, the rest torque bounds linear in ρ), {r['jac_nnz']:,} Jacobian non-zeros; "
                  f"agrees with the conic SUF to {r['max_rel_diff_vs_conic']:.1e} (relative).")
        else:
            print(f"Ours, conic at {r['rate_hz']:g} Hz: {r['n_points']} SOCPs, {r['n_vars']:,} variables, "
                  f"{r['n_equalities']:,} equalities, {r['n_cones']:,} second-order cones + {r['n_linear']:,} linear "
                  f"rows, {r['jac_nnz']:,} non-zeros in A; Clarabel on {r['n_problems']} block-diagonal problems of "
                  f"{r['chunk']} points, {r['iterations_per_problem']:.1f} IPM iterations each; "
                  f"time split: Jacobians {r['jacobians_s']:.3f} s, build {r['build_s']:.3f} s, "
                  f"Clarabel {r['solver_s']:.3f} s.")
    return 0


if __name__ == "__main__":
    sys.exit(main())
