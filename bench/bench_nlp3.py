"""NLP 3 on the valve task (turn_wheel, 4 s) at 50 and 100 Hz from random base poses, beside the
paper's Table 1 (solve time, iterations) and Table 2 (problem size).

Usage: roloma bench nlp3 [--json] [--rates 50 100] [--runs 3] [--seed 0] [--start fixed|free]
                         [--no-floor] [--ipopt JSON] [--exact-floor-rounds N]

Each run moves the robot's start pose by a random translation (±5 cm in x and y) and yaw (±10°)
relative to the wheel (same offsets as `roloma bench nlp1`), solves NLP 1 (baseline, the warm start),
its SUF analysis (conic NLP 2) and NLP 3 as `planner.solve_robust` does, in both formulations (`--formulations`:
the exact-robust vertex rows and the paper's linear response) from the same NLP 1 solution; "exact SUF" is the
change of the exact SUF's mean from the baseline. Reported: the NLP 3 solver
wall time ("NLP 3") and the total including the warm start (NLP 1 set-up + solve, SUF analysis,
NLP 3 set-up + solve). IPOPT's own timing statistics (print_timing_statistics, written to a temporary
output file) split the NLP 3 time into the KKT solves (MUMPS factorisation + back-solves), the
function/derivative evaluations (compiled kernels) and the rest of IPOPT. With the floor, the exact-robust
formulation also re-solves with exact cuts until no mesh point is below the baseline's exact SUF
(`planner._exact_floor`; up to `--exact-floor-rounds` times, default config/solver.yaml's nlp3.exact_floor_rounds):
its NLP 3 time and iterations include those re-solves (`exact_floor_resolves`, and `exact_floor_points_below` the
mesh points still below, medians), IPOPT's breakdown is of the last one.

--ipopt: IPOPT options for NLP 3 on top of config/solver.yaml's `nlp3` (default none: the configuration,
a monotone barrier from μ = 1e-5 × 100 / N intervals). Setting `mu_init` there fixes it at every rate.
--blas-threads: OpenBLAS threads of CasADi's IPOPT/MUMPS (default $OPENBLAS_NUM_THREADS, else 1 —
single-threaded like the paper's Table 1; measured: 2 threads give the same wall time on 2 cores and
twice the CPU time, most of it spinning in the kernel when other processes share the cores).
"""
from __future__ import annotations

import math
import os
import re
import statistics
import tempfile

from bench.calibration import emit
from roloma_planner.cli.args import (ArgumentParser, description, nonnegative_int, parse_json_object, positive_float,
                                     positive_int)


PAPER = {  # Ferrolho et al. 2023, Table 1 (Apple M1, Knitro; iterations in parentheses) and Table 2 (100 Hz)
    50.0: {"mean_s": 26.0, "iterations": 1500},
    100.0: {"mean_s": 38.0, "iterations": 240, "n_vars": 47248, "n_constraints": 8000 + 32418 + 22400,
            "jac_nnz": 993738},
}

_TIMING_KEYS = ("OverallAlgorithm", "PDSystemSolverTotal", "LinearSystemSymbolicFactorization",
                "LinearSystemFactorization", "LinearSystemBackSolve", "Function Evaluations",
                "Equality constraints", "Inequality constraints", "Equality constraint Jacobian",
                "Inequality constraint Jacobian", "Lagrangian Hessian", "UpdateHessian",
                "ComputeAcceptableTrialPoint", "CheckConvergence", "InitializeIterates")


def parse_ipopt_timing(text: str) -> dict:
    """{name: wall seconds} from IPOPT's 'Timing Statistics' block (print_timing_statistics)."""
    out = {}
    block = text.split("Timing Statistics:", 1)[-1] if "Timing Statistics:" in text else ""
    for line in block.splitlines():
        m = re.match(r"\s*([A-Za-z0-9 ]+?)\.*:\s+([0-9.]+) \(sys:\s+([0-9.]+) wall:\s+([0-9.]+)\)", line)
        if m:
            out[m.group(1).strip()] = float(m.group(4))
            out[m.group(1).strip() + " cpu"] = float(m.group(2)) + float(m.group(3))   # user + sys
    for key, pat in (("ipopt_s", r"Total seconds in IPOPT \(w/o function evaluations\)\s*=\s*([0-9.]+)"),
                     ("function_s", r"Total seconds in NLP function evaluations\s*=\s*([0-9.]+)")):
        m = re.search(pat, text)
        if m:
            out[key] = float(m.group(1))
    return out


def _breakdown(tm: dict, solve_s: float) -> dict:
    """Fractions of the NLP 3 solver wall time: KKT solves, function evaluations, rest of IPOPT,
    outside IPOPT (CasADi call overhead)."""
    overall = tm.get("OverallAlgorithm", math.nan)
    kkt = tm.get("PDSystemSolverTotal", math.nan)
    fev = tm.get("Function Evaluations", math.nan)
    return {"kkt_s": kkt, "functions_s": fev, "ipopt_other_s": overall - kkt - fev,
            "cpu_s": tm.get("OverallAlgorithm cpu", math.nan),
            "outside_ipopt_s": solve_s - overall, "overall_s": overall,
            "backsolve_s": tm.get("LinearSystemBackSolve", math.nan),
            "hessian_s": tm.get("Lagrangian Hessian", math.nan),
            "jacobian_s": tm.get("Equality constraint Jacobian", 0.0) + tm.get("Inequality constraint Jacobian", 0.0),
            "constraints_s": tm.get("Equality constraints", 0.0) + tm.get("Inequality constraints", 0.0)}


def run(rates, runs, seed, start="fixed", floor=True, ipopt=None, quiet=False, formulations=("vertices", "paper"),
        exact_floor_rounds=None):
    """One row per rate and NLP 3 formulation; every formulation starts from the same NLP 1 solution."""
    import copy
    import time

    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.nlp.transcription import solve

    from bench.bench_nlp1 import valve_setup

    robot, task, target, offsets = valve_setup(runs, seed)
    rows = []
    tmpdir = tempfile.mkdtemp(prefix="roloma_bench_nlp3_")
    for rate in rates:
        per = {f: [] for f in formulations}
        st = {}
        for i, (x, y, yaw) in enumerate(offsets):
            pb = task.problem(robot, robot.standing(x, y, yaw), target, {"rate_hz": rate}, "robust", start=start)
            pb1 = copy.copy(pb)
            pb1.objective = "baseline"
            t0 = time.perf_counter()
            r1 = solve(pb1, progress=None)
            nlp1_total = time.perf_counter() - t0
            if not r1.success:
                for f in formulations:
                    per[f].append({"success": False, "status": "baseline: " + r1.status, "nlp3_s": math.nan,
                                   "total_s": math.nan, "iterations": 0, "timing": {}})
                continue
            exact1 = exact_suf_profile(robot, r1.trajectory).suf.mean()
            for form in formulations:
                rec, st[form] = _solve_one(robot, pb, form, r1, nlp1_total, exact1, floor, ipopt,
                                           os.path.join(tmpdir, f"nlp3_{form}_{rate:g}_{i}.txt"), exact_floor_rounds)
                per[form].append(rec)
                if not quiet:
                    b = rec["timing"]
                    print(f"  {rate:5.0f} Hz  offset ({x:+.3f} m, {y:+.3f} m, {math.degrees(yaw):+5.1f} deg) {form:8s}: "
                          f"NLP 1 {r1.iterations} it {r1.solve_time_s:.2f} s | NLP 3 {rec['status']}, "
                          f"{rec['iterations']} it, {rec['nlp3_s']:.2f} s (CPU {b.get('cpu_s', math.nan):.2f} s; KKT "
                          f"{b.get('kkt_s', math.nan):.2f} s, functions {b.get('functions_s', math.nan):.2f} s) | "
                          f"total {rec['total_s']:.2f} s | exact SUF mean {rec['exact_increase_pct']:+.1f} %"
                          + _floor_text(rec.get("exact_floor")), flush=True)
        for form in formulations:
            rows.append(_row(rate, form, start, floor, ipopt, runs, per[form], st.get(form)))
    return rows


def _floor_text(floor: dict | None) -> str:
    """The exact floor's outcome for a run's line ("" when it did not run)."""
    if not floor or "points_below" not in floor:
        return ""
    return (f" | exact floor: {floor['rounds']} re-solves, {floor['cuts']} cuts, {floor['points_below']} mesh points "
            f"below, margin {floor['margin_after_n']:+.2f} N")


def _solve_one(robot, pb, form: str, r1, nlp1_total: float, exact1: float, floor: bool, ipopt, log: str,
               exact_floor_rounds=None):
    """NLP 3 of formulation `form` warm-started from the NLP 1 result r1: (record, solver stats)."""
    import copy

    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.planner import solve_robust

    pb = copy.copy(pb)
    pb.robust_formulation = form
    opts = dict(ipopt or {})
    opts.update({"print_timing_statistics": "yes", "output_file": log, "file_print_level": 3})
    r3 = solve_robust(pb, guess=r1.trajectory, floor=floor, solver_options=opts, progress=None,
                      exact_floor_rounds=exact_floor_rounds)
    total = nlp1_total + r3.stats.get("total_s", math.nan)
    try:
        with open(log) as f:
            tm = parse_ipopt_timing(f.read())
    except OSError:
        tm = {}
    exact3 = exact_suf_profile(robot, r3.trajectory).suf.mean() if r3.success else math.nan
    rec = {"success": r3.success, "status": r3.status, "nlp3_s": r3.solve_time_s, "total_s": total,
           "iterations": r3.iterations, "nlp1_s": r1.solve_time_s, "nlp1_iterations": r1.iterations,
           "nlp1_build_s": r1.stats["build_s"], "nlp3_build_s": r3.stats["build_s"],
           "suf_s": (r3.trajectory.meta.get("baseline", {}).get("suf_solve_s") if r3.trajectory else None),
           "exact_increase_pct": 100.0 * (exact3 / exact1 - 1.0), "timing": _breakdown(tm, r3.solve_time_s),
           "exact_floor": r3.stats.get("exact_floor")}
    return rec, r3.stats


def _row(rate, form, start, floor, ipopt, runs, per: list, st) -> dict:
    """The JSON line of one rate and formulation (medians over the runs)."""
    ok = [p for p in per if p["success"]]
    use = ok or per
    times = [p["nlp3_s"] for p in use]
    totals = [p["total_s"] for p in use]

    def med(key, sub=None):
        """The median over the runs of p[key], or of p[sub][key]; NaN if no run has it."""
        vals = [((p.get(sub) or {}).get(key) if sub else p.get(key)) for p in use]
        vals = [v for v in vals if v is not None and not (isinstance(v, float) and math.isnan(v))]
        return statistics.median(vals) if vals else math.nan

    timing = {k: med(k, "timing") for k in ("kkt_s", "functions_s", "ipopt_other_s", "outside_ipopt_s", "cpu_s",
                                        "overall_s", "backsolve_s", "hessian_s", "jacobian_s", "constraints_s")}
    return {"problem": "nlp3", "task": "turn_wheel", "formulation": form, "rate_hz": rate, "start": start,
            "floor": floor, "ipopt": ipopt or {},
            "n_vars": st["n_vars"] if st else None, "n_constraints": st["n_constraints"] if st else None,
            "jac_nnz": st["jac_nnz"] if st else None, "hess_nnz": st["hess_nnz"] if st else None,
            "runs": runs, "solved": len(ok),
            "mean_s": statistics.mean(times) if times else math.nan,
            "median_s": statistics.median(times) if times else math.nan,
            "total_mean_s": statistics.mean(totals) if totals else math.nan,
            "total_median_s": statistics.median(totals) if totals else math.nan,
            "iterations": statistics.median([p["iterations"] for p in use]) if use else 0,
            "mean_iterations": statistics.mean([p["iterations"] for p in use]) if use else 0,
            "exact_increase_median_pct": med("exact_increase_pct"),
            "nlp1_median_s": med("nlp1_s"), "suf_median_s": med("suf_s"),
            "build_median_s": med("nlp3_build_s"), "timing_median": timing,
            "exact_floor_resolves": statistics.median([(p.get("exact_floor") or {}).get("rounds", 0) for p in use])
            if use else 0,
            "exact_floor_points_below": med("points_below", "exact_floor"),
            "statuses": [p["status"] for p in per], "paper": PAPER.get(rate, {})}


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench nlp3", description=description(__doc__))
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--rates", type=positive_float, nargs="+", default=[50.0, 100.0])
    ap.add_argument("--runs", type=positive_int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--start", choices=["fixed", "free"], default="fixed")
    ap.add_argument("--no-floor", action="store_true", help="NLP 3 without the baseline's SUF as lower bound")
    ap.add_argument("--formulations", nargs="+", choices=["vertices", "paper"], default=["vertices", "paper"],
                    help="NLP 3 formulations, each from the same NLP 1 solution (default both)")
    ap.add_argument("--ipopt", default=None,
                    help="NLP 3 IPOPT options as JSON, on top of config/solver.yaml (default: none)")
    ap.add_argument("--exact-floor-rounds", type=nonnegative_int, default=None, metavar="N",
                    help="vertices with the floor: up to N re-solves with exact cuts (default from config/solver.yaml)")
    ap.add_argument("--blas-threads", type=positive_int, default=None,
                    help="OpenBLAS threads (default: $OPENBLAS_NUM_THREADS, else 1)")
    args = ap.parse_args(argv)
    # read by OpenBLAS when CasADi loads its IPOPT plugin (at the first solve of this process)
    if args.blas_threads is not None:
        os.environ["OPENBLAS_NUM_THREADS"] = str(args.blas_threads)
    else:
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    ipopt = parse_json_object(args.ipopt, "--ipopt")
    rows = run(args.rates, max(1, args.runs), args.seed, args.start, not args.no_floor, ipopt, quiet=args.json,
               formulations=tuple(args.formulations), exact_floor_rounds=args.exact_floor_rounds)
    for r in rows:
        r["blas_threads"] = os.environ.get("OPENBLAS_NUM_THREADS")
    if args.json:
        for r in rows:
            emit(r)
        return 0
    print(f"\nNLP 3, turn_wheel 4 s, start {args.start}, floor {not args.no_floor}, IPOPT overrides {ipopt}, "
          f"OpenBLAS threads {os.environ.get('OPENBLAS_NUM_THREADS')}")
    print(f"{'rate':>5} {'formulation':>11} {'vars':>7} {'constr':>7} {'jac nnz':>8} | {'NLP3 mean':>9} {'median':>7} | "
          f"{'total mean':>10} {'median':>7} | {'iter':>5} {'solved':>6} | {'exact SUF':>9} | paper: {'s':>5} "
          f"{'iter':>5} {'vars':>6} {'jac nnz':>8}")
    for r in rows:
        p = r["paper"]
        print(f"{r['rate_hz']:5.0f} {r['formulation']:>11} {r['n_vars']:7d} {r['n_constraints']:7d} {r['jac_nnz']:8d} | "
              f"{r['mean_s']:9.2f} {r['median_s']:7.2f} | {r['total_mean_s']:10.2f} {r['total_median_s']:7.2f} | "
              f"{r['iterations']:5.0f} {r['solved']:>3}/{r['runs']:<2} | {r['exact_increase_median_pct']:+8.1f}% | "
              f"{p.get('mean_s', float('nan')):12.2f} "
              f"{p.get('iterations', 0):5d} {p.get('n_vars', 0):6d} {p.get('jac_nnz', 0):8d}")
    print("\nwhere the NLP 3 time goes (medians, s):")
    for r in rows:
        t = r["timing_median"]
        tot = r["median_s"]
        pct = (lambda v: 100.0 * v / tot if tot and not math.isnan(v) else math.nan)
        print(f"  {r['rate_hz']:5.0f} Hz {r['formulation']}: KKT solves (MUMPS) {t['kkt_s']:.2f} ({pct(t['kkt_s']):.0f} %), "
              f"function/derivative evaluations {t['functions_s']:.2f} ({pct(t['functions_s']):.0f} %; "
              f"Hessian {t['hessian_s']:.2f}, Jacobian {t['jacobian_s']:.2f}), rest of IPOPT "
              f"{t['ipopt_other_s']:.2f} ({pct(t['ipopt_other_s']):.0f} %), outside IPOPT "
              f"{t['outside_ipopt_s']:.2f}; IPOPT CPU time {t['cpu_s']:.2f} (wall/CPU > 1: other processes share "
              f"the cores); warm start: NLP 1 {r['nlp1_median_s']:.2f}, SUF {r['suf_median_s']:.2f}, "
              f"NLP 3 set-up {r['build_median_s']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
