"""Evaluation time of the CasADi inverse dynamics (SX interpreted and code-generated) vs Pinocchio.

Usage: python -m bench.bench_dynamics [--json] [--fresh] [--opt -O1] [--batch 1000]

Rows (µs per evaluation, median over repeats):
- `*_call_numpy`: one Python call with numpy arguments (numpy -> DM conversion costs ~10 µs per argument);
- `*_call_dm`: one Python call with casadi DM arguments (~7–10 µs of Python call overhead);
- `*_map`:  `fn.map(batch)` evaluated once, time / batch (the kernel's own cost inside casadi).
`--json` prints one JSON object per line: name, us_per_call, and n_instructions (SX rows) or compile_s,
cache_hit, opt, compiled (code-generated rows; compile_s is the load time on a cache hit).
`--fresh` compiles into a temporary cache directory (measures the compile time).
"""
from __future__ import annotations

import os
import statistics
import sys
import tempfile
import time

import numpy as np

from bench.calibration import emit as emit_json
from roloma_planner.cli.args import ArgumentParser, description, positive_int


def _median_us(fun, n_inner: int, repeats: int) -> float:
    fun()                                            # warm up
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(n_inner):
            fun()
        times.append((time.perf_counter() - t0) / n_inner)
    return statistics.median(times) * 1e6


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench dynamics", description=description(__doc__))
    ap.add_argument("--json", action="store_true", help="one JSON object per line")
    ap.add_argument("--fresh", action="store_true", help="compile into a temporary cache (time the compile)")
    ap.add_argument("--opt", default="-O1", choices=["-O0", "-O1", "-O2", "-O3"],
                    help="C compiler optimisation flag (default -O1)")
    ap.add_argument("--batch", type=positive_int, default=1000, help="evaluations per map call")
    ap.add_argument("--repeats", type=positive_int, default=21)
    args = ap.parse_args(argv)
    if args.fresh:
        os.environ["ROLOMA_CACHE_DIR"] = tempfile.mkdtemp(prefix="roloma_bench_")

    import casadi as ca
    import pinocchio as pin

    from roloma_planner.nlp.codegen import compile_function, compile_stats
    from roloma_planner.model.dynamics import SymbolicDynamics
    from roloma_planner.model.mrp import pin_q_to_xq
    from roloma_planner.model.robot import load_robot

    rows = []

    def emit(name, us, **extra):
        row = {"name": name, "us_per_call": round(us, 3), **extra}
        rows.append(row)
        if args.json:
            emit_json(row)
        else:
            ext = "  ".join(f"{k}={v}" for k, v in extra.items())
            print(f"{name:34s} {us:10.2f} us  {ext}", flush=True)

    robot = load_robot()
    m = robot.model
    d = m.createData()
    rng = np.random.default_rng(0)
    q = robot.random_configuration(rng)
    x = pin_q_to_xq(q)
    v = rng.normal(size=m.nv)
    a = rng.normal(size=m.nv)
    lam = rng.normal(size=3 * len(robot.foot_frames)) * 100
    args_np = (x, v, a, lam)
    args_dm = tuple(ca.DM(z) for z in args_np)

    t0 = time.perf_counter()
    sd = SymbolicDynamics(robot)
    fid = sd.inverse_dynamics
    fjac = sd.inverse_dynamics_jacobian
    build_s = time.perf_counter() - t0
    if not args.json:
        print(f"# casadi {ca.__version__}, pinocchio {pin.__version__}, SX build {build_s:.2f} s, "
              f"batch {args.batch}, median of {args.repeats}")

    kernels = {"casadi_id": fid, "casadi_id_jac": fjac}
    compiled = {}
    for name, fn in kernels.items():
        n0 = compile_stats["compiled"]
        t0 = time.perf_counter()
        compiled[name] = compile_function(fn, opt=args.opt)
        compiled[name + "_compile_s"] = time.perf_counter() - t0
        compiled[name + "_cache_hit"] = compile_stats["compiled"] == n0

    B = args.batch
    batch_args = [np.tile(np.asarray(z).reshape(-1, 1), (1, B)) for z in args_np]
    for name, fn in kernels.items():
        for variant, f in (("sx", fn), ("codegen", compiled[name])):
            extra = {"n_instructions": fn.n_instructions()} if variant == "sx" else \
                {"compile_s": round(compiled[name + "_compile_s"], 2), "cache_hit": compiled[name + "_cache_hit"],
                 "opt": args.opt, "compiled": f.class_name() == "External"}
            n_inner = 200 if "jac" not in name else 50
            emit(f"{name}_{variant}_call_numpy", _median_us(lambda: f(*args_np), n_inner, args.repeats), **extra)
            emit(f"{name}_{variant}_call_dm", _median_us(lambda: f(*args_dm), n_inner, args.repeats), **extra)
            fm = f.map(B)
            emit(f"{name}_{variant}_map", _median_us(lambda: fm(*batch_args), 1, args.repeats) / B, **extra)

    pin.rnea(m, d, q, v, a)
    emit("pin_rnea", _median_us(lambda: pin.rnea(m, d, q, v, a), 2000, args.repeats))
    fext = pin.StdVec_Force()
    for _ in range(m.njoints):
        fext.append(pin.Force.Random())
    emit("pin_rnea_fext", _median_us(lambda: pin.rnea(m, d, q, v, a, fext), 2000, args.repeats))
    emit("pin_computeRNEADerivatives",
         _median_us(lambda: pin.computeRNEADerivatives(m, d, q, v, a), 500, args.repeats))
    emit("pin_computeRNEADerivatives_fext",
         _median_us(lambda: pin.computeRNEADerivatives(m, d, q, v, a, fext), 500, args.repeats))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
