"""Research (issue 18, bench/NLP1_SPEED_STUDY.md): NLP 1 with each stance foot's force in the friction pyramid's
generator form, λ_f = R_f β_f with β_f >= 0 (4 bounded variables instead of 3 free ones, 5 inequality rows and their
slacks per stance foot and interval). The same NLP (the same feasible set and objective), written as a linear change of
variables X = T x' around the transcription's own functions; IPOPT with NLP 1's options on both, from the same
offsets in the same run. Prints time, iterations, IPOPT's KKT time (PDSystemSolverTotal) and the objective.

Usage: python -m bench.research.generator_friction RATE_HZ [OFFSETS]
"""
import itertools
import os
import re
import statistics
import sys
import tempfile
import time

import casadi as ca
import numpy as np
from scipy.optimize import nnls

from bench.bench_nlp1 import valve_setup
from bench.calibration import calibration_s
from roloma_planner.nlp.transcription import Transcription, solver_options

def rays_of(A):
    """The extreme rays (3 x 4, unit) of the pyramid {f: A f <= 0} whose last row is -n."""
    n = -A[-1] / np.linalg.norm(A[-1])
    out = []
    for a, b in itertools.combinations(A[:-1], 2):
        r = np.cross(a, b)
        if np.linalg.norm(r) < 1e-12:
            continue
        r = r if r @ n > 0 else -r
        r /= np.linalg.norm(r)
        if np.all(A @ r <= 1e-9):
            out.append(r)
    return np.array(out).T          # 3 x n_rays

def timing(path):
    """IPOPT's KKT time [s, wall] from its output file."""
    t = open(path).read()
    m = re.search(r"PDSystemSolverTotal\.*:\s+([0-9.]+) \(sys:\s+([0-9.]+) wall:\s+([0-9.]+)", t)
    return float(m.group(3)) if m else float('nan')

def generator_form(tr, nlp, jac_g, hess_lag, lbg, ubg, z0):
    """The NLP in x' (friction rows dropped, the pyramids' forces as β >= 0), its derivatives and bounds."""
    fr, fc, fv = tr.fric
    nf, ng = tr.n_fric, lbg.size
    keep = ng - nf
    groups = {}
    for r in range(nf):
        cols = tuple(sorted(fc[fr == r].tolist()))
        groups.setdefault(cols, []).append(r)
    n_old = tr.n_decision
    grouped = set(c for cols in groups for c in cols)
    rest = [c for c in range(n_old) if c not in grouped]
    Ti, Tj, Tv = [], [], []
    col = 0
    lbx, ubx, x0 = [], [], []
    for c in rest:
        Ti.append(c)
        Tj.append(col)
        Tv.append(1.0)
        lbx.append(tr.lbx[c])
        ubx.append(tr.ubx[c])
        x0.append(z0[c])
        col += 1
    for cols, rows in groups.items():
        A = np.zeros((len(rows), 3))
        for i, r in enumerate(rows):
            sel = fr == r
            for cc, v in zip(fc[sel], fv[sel]):
                A[i, cols.index(cc)] = v
        R = rays_of(A)
        assert R.shape[1] == 4, R.shape
        beta, _ = nnls(R, z0[list(cols)])
        for j in range(R.shape[1]):
            for a in range(3):
                Ti.append(cols[a])
                Tj.append(col)
                Tv.append(R[a, j])
            lbx.append(0.0)
            ubx.append(np.inf)
            x0.append(max(beta[j], 1e-3))
            col += 1
    T = ca.DM.triplet(Ti, Tj, ca.DM(Tv), n_old, col)
    xs = ca.MX.sym("x", col)
    X = ca.mtimes(T, xs)
    _, J_full = jac_g(X, ca.MX(0, 1))
    g = ca.substitute(nlp["g"], nlp["x"], X)[:keep]
    J = ca.mtimes(J_full[:keep, :], T)
    f = ca.substitute(nlp["f"], nlp["x"], X)
    lam_f, lam_g = ca.MX.sym("lf"), ca.MX.sym("lg", keep)
    H = hess_lag(X, ca.MX(0, 1), lam_f, ca.vertcat(lam_g, ca.MX.zeros(nf)))
    Hf = H + H.T - ca.diag(ca.diag(H))
    Hn = ca.triu(ca.mtimes([T.T, Hf, T]))
    jf = ca.Function("nlp_jac_g", [xs, ca.MX.sym("p", 0)], [g, J], ["x", "p"], ["g", "jac_g_x"])
    hf = ca.Function("nlp_hess_lag", [xs, ca.MX.sym("p", 0), lam_f, lam_g], [Hn], ["x", "p", "lam_f", "lam_g"],
                     ["triu_hess_gamma_x_x"])
    return {"x": xs, "f": f, "g": g}, jf, hf, np.array(lbx), np.array(ubx), np.array(x0), lbg[:keep], ubg[:keep], T

def main(argv: list[str]) -> None:
    rate = float(argv[0])
    runs = int(argv[1]) if len(argv) > 1 else 2
    robot, task, target, offsets = valve_setup(runs, 0)
    calib = calibration_s()
    rows = {"original": [], "generators": []}
    tmp = tempfile.mkdtemp()
    for i, (x, y, yaw) in enumerate(offsets):
        pb = task.problem(robot, robot.standing(x, y, yaw), target, {"rate_hz": rate}, "baseline")
        for form in ("original", "generators"):
            tr = Transcription(pb)
            nlp, jac_g, hess_lag = tr.build()
            lbg, ubg = tr.bounds_g()
            z0 = tr.initial_guess(None)
            log = os.path.join(tmp, f"{form}_{i}.txt")
            popts = solver_options("ipopt", {"print_timing_statistics": "yes", "output_file": log,
                                             "file_print_level": 3}, "nlp1")
            common = {"print_time": False, "calc_lam_p": False, "ipopt": popts}
            if form == "original":
                args = dict(x0=z0, lbx=tr.lbx, ubx=tr.ubx, lbg=lbg, ubg=ubg)
                S = ca.nlpsol("s", "ipopt", nlp, {"jac_g": jac_g, "hess_lag": hess_lag, **common})
            else:
                nlp2, jf, hf, lbx, ubx, x0, lbg2, ubg2, T = generator_form(tr, nlp, jac_g, hess_lag, lbg, ubg, z0)
                args = dict(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg2, ubg=ubg2)
                S = ca.nlpsol("s", "ipopt", nlp2, {"jac_g": jf, "hess_lag": hf, **common})
            t0 = time.perf_counter()
            sol = S(**args)
            wall = time.perf_counter() - t0
            st = S.stats()
            rows[form].append((wall, st["iter_count"], float(sol["f"]), st["success"], timing(log)))
            print(f"{rate:g} Hz offset {i} {form:10s}: {st['return_status']} {st['iter_count']} it {wall:.2f} s, "
                  f"KKT {timing(log):.2f} s, f {float(sol['f']):.9f}", flush=True)
    for form, r in rows.items():
        print(f"SUMMARY {rate:g} Hz {form}: mean {statistics.mean(a[0] for a in r):.2f} s, iterations "
              f"{[a[1] for a in r]}, KKT mean {statistics.mean(a[4] for a in r):.2f} s, calibration {calib:.4f} s")


if __name__ == "__main__":
    main(sys.argv[1:])
