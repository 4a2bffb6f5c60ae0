"""The `roloma` command: one entry point, one subcommand per job.

Each subcommand lives with the code it drives; this module only parses the command line and
imports the implementation lazily, so `roloma --help` is fast and needs no ROS.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

from roloma_planner.cli.args import (ArgumentParser, UsageError, description, nonnegative_int,  # noqa: F401
                                     output_dir, output_file, parse_floats, parse_json_object, parse_pose,
                                     positive_float, positive_int)
from roloma_planner.nlp.solver_settings import ROBUST_FORMULATIONS

# Modules that add their own subcommands: each has `register(subparsers)` and imports its heavy
# dependencies inside the handlers (so `roloma --help` stays fast).
COMMAND_MODULES = ("roloma_planner.cli.analysis", "roloma_planner.cli.sim_commands", "roloma_planner.cli.ros_commands",
                   "roloma_planner.cli.reproduce", "roloma_planner.cli.library", "roloma_planner.cli.soak",
                   "roloma_planner.cli.mission")


def _cmd_prepare(args: argparse.Namespace) -> int:
    """Generate cached assets: converted visual meshes, the compiled NLP kernels, the latency witness."""
    import time

    from roloma_planner.config import cache_dir
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.transcription import kernels_for, robust_formulation
    from roloma_sim.meshes import ensure_meshes

    meshes = ensure_meshes()
    print(f"[prepare] {len(meshes)} visual meshes ready in {cache_dir() / 'meshes'}", flush=True)
    t0 = time.perf_counter()
    robot = load_robot()
    kernels = kernels_for(robot, robot.ee_frame)
    kernels.robust(robot.ee_frame, robust_formulation()[1])      # NLP 3 of the configured formulation
    kernels.cut(robot.ee_frame)                                  # and its exact cuts (`planner._exact_floor`)
    kernels.loaded_dynamics(robot.ee_frame)                      # NLP 1 with a known gripper load (pull_rope)
    print(f"[prepare] NLP kernels ready in {cache_dir() / 'codegen'} ({time.perf_counter() - t0:.1f} s)")
    from roloma_planner.system.host_latency import witness_binary

    print(f"[prepare] host latency witness ready: {witness_binary()}")
    return 0


def _cmd_render(args: argparse.Namespace) -> int:
    import numpy as np

    from roloma_planner.model.robot import load_robot
    from roloma_sim.render import render_png

    robot = load_robot()
    q = robot.q_standing.copy() if args.q is None else np.array(parse_floats(args.q, "--q (Pinocchio q)", robot.nq))
    render_png(q, args.out, width=args.width, height=args.height)
    print(f"[render] wrote {args.out}")
    return 0


def _cmd_model(args: argparse.Namespace) -> int:
    from roloma_planner.model.robot import load_robot
    from roloma_sim.scene import Scene

    scene = Scene(load_robot())
    scene.to_mjcf(args.mjcf)
    print(f"[model] wrote {args.mjcf}")
    return 0


def _plan_from_library(args, robot, q0, target, params, sink):
    """`roloma plan --library`: the SolveResult served from the library (stats["source"] "library", the
    trajectory already checked) or of a warm-started or cold solve."""
    from roloma_planner.library.lookup import serve
    from roloma_planner.library.store import open_existing

    objective = "robust" if args.objective == "robust" else "baseline"
    with open_existing(args.library) as lib:
        served = serve(lib, args.task, q0, target, params, objective, robot=robot, progress=sink)
    d = served.distance
    near = (f"nearest entry {served.entry.id}: {d['position_m'] * 100:.1f} cm, {d['yaw_deg']:.1f} deg, "
            f"{d.get('joints_rad', 0.0):.3f} rad" if served.entry is not None else "no entry")
    print(f"[plan] {args.task}: {served.source} ({near}; lookup {served.lookup_s:.3f} s)"
          + (f"; not served: {served.why_not_served}" if served.why_not_served else ""))
    return served.result


def _cmd_plan(args: argparse.Namespace) -> int:
    import math

    from roloma_planner.planner import plan
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.transcription import PlanningError, print_progress, robust_formulation
    from roloma_planner.nlp.verify import check_trajectory
    from roloma_planner.library.build import task_target
    from roloma_planner.system.progress import Progress, solve_progress

    if args.exact_floor_rounds is not None:
        if args.objective != "robust" or args.library is not None:
            raise UsageError("--exact-floor-rounds is for a solved robust plan: --objective robust, without --library")
        if robust_formulation(args.robust_formulation)[1] == 0:
            raise UsageError("--exact-floor-rounds needs the exact-robust formulation (vertices), not the paper's")
    robot = load_robot()
    params = parse_json_object(args.params)
    if args.rate_hz is not None:
        params["rate_hz"] = args.rate_hz
    if args.duration is not None:
        params["duration"] = args.duration
    x, y, yaw = args.base_offset
    q0 = robot.standing(x, y, math.radians(yaw))
    bar = Progress(f"plan {args.task}")
    sink = None if args.quiet else print_progress if args.verbose else solve_progress(bar)
    try:
        target = parse_pose(args.target)
        if target is None and any(args.base_offset):        # the target stays where the nominal stance has it
            target = task_target(args.task, params, robot)
        if args.library is not None:
            res = _plan_from_library(args, robot, q0, target, params, sink)
        else:
            res = plan(args.task, q_start=q0, target=target, params=params, objective=args.objective,
                       solver=args.solver, progress=sink, robust_formulation=args.robust_formulation,
                       exact_floor_rounds=args.exact_floor_rounds)
    except (PlanningError, ValueError) as e:
        bar.close()
        print(f"error: {e}", file=sys.stderr)
        return 2
    bar.close()
    st = res.stats
    served = st.get("source") == "library"             # (checked when it was served)
    if not served:
        print(f"[plan] {args.task}: {res.status} after {res.iterations} iterations in {res.solve_time_s:.2f} s "
              f"({st['n_vars']} variables, {st['n_constraints']} constraints, {st['jac_nnz']} Jacobian non-zeros)")
    if res.trajectory is not None:
        chk = res.trajectory.meta["checks"] if served else check_trajectory(robot, res.trajectory)
        res.trajectory.meta["checks"] = chk
        out = res.trajectory.save(args.out if res.success else args.out.replace(".npz", ".failed.npz"))
        print(f"[plan] checks: EoM residual {chk['eom_abs']:.2e} (rel {chk['eom_rel']:.1e}), stance drift "
              f"{chk['stance_drift'] * 1e3:.3f} mm, EE error {chk['ee_pos_err'] * 1e3:.3f} mm")
        print(f"[plan] wrote {out}" + ("" if res.success else " (last iterate of a failed solve)"))
    ef = st.get("exact_floor")
    if ef and "points_below" in ef:
        print(f"[plan] exact SUF: mean {ef['plan_mean_n']:.1f} N against the baseline's {ef['baseline_mean_n']:.1f} N "
              f"({100.0 * (ef['plan_mean_n'] / ef['baseline_mean_n'] - 1.0):+.1f} %)")
        hint = ("; --exact-floor-rounds N re-solves until none is" if ef["points_below"] and not ef["rounds_allowed"]
                else "")
        print(f"[plan] exact floor: re-solves {ef['rounds']}, exact cuts {ef['cuts']}, mesh points below the "
              f"baseline's exact SUF {ef['points_below']} (smallest margin {ef['margin_after_n']:+.3f} N){hint}")
    elif ef:
        print(f"[plan] exact floor: not applied ({ef.get('error')})")
    if not res.success:
        print(f"error: {res.reason}", file=sys.stderr)
        return 1
    return 0


def _cmd_demo(args: argparse.Namespace) -> int:
    from roloma_planner.cli.demo import run_demo

    return run_demo(args.out, sim_rtf=args.sim_rtf)


# benchmark name -> module with main(argv) in bench/
BENCHMARKS = {"dynamics": "bench.bench_dynamics", "nlp1": "bench.bench_nlp1", "nlp2": "bench.bench_nlp2",
              "nlp3": "bench.bench_nlp3", "sim": "bench.bench_sim", "latency": "bench.bench_latency",
              "pace": "bench.bench_pace", "library": "bench.bench_library", "peers": "bench.bench_peers"}


def _cmd_bench(args: argparse.Namespace) -> int:
    try:
        mod = importlib.import_module(BENCHMARKS[args.what])
    except ModuleNotFoundError as e:
        if e.name != BENCHMARKS[args.what]:
            raise
        print(f"error: benchmark '{args.what}' is not available in this version", file=sys.stderr)
        return 2
    # the benchmark's own options: `bench X --json -- ARGS` and `bench X -- ARGS --json` both arrive here
    rest = [a for a in args.rest if a != "--"]
    from roloma_planner.nlp.transcription import PlanningError
    from roloma_planner.validation import ValidationError

    try:
        return int(mod.main(rest + (["--json"] if args.json else [])) or 0)
    except (PlanningError, ValidationError) as e:      # the benchmark's task, rate or pose as asked cannot be posed
        raise UsageError(str(e)) from None


def build_parser() -> argparse.ArgumentParser:
    p = ArgumentParser(prog="roloma", description=description(__doc__))
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    s = sub.add_parser("prepare", help="generate cached assets (meshes)")
    s.set_defaults(func=_cmd_prepare)

    s = sub.add_parser("render", help="write a PNG of the robot in the scene (headless)")
    s.add_argument("--out", type=output_file, default="out/robot.png", help="PNG path")
    s.add_argument("--q", help="configuration, 25 comma-separated numbers (default: standing)")
    s.add_argument("--width", type=positive_int, default=640)
    s.add_argument("--height", type=positive_int, default=480)
    s.set_defaults(func=_cmd_render)

    s = sub.add_parser("model", help="export the simulator's robot-and-scene model")
    s.add_argument("--mjcf", type=output_file, required=True, help="MJCF XML output path")
    s.set_defaults(func=_cmd_model)

    s = sub.add_parser("plan", help="solve a task and write the trajectory (.npz)")
    s.add_argument("task", help="task name, e.g. turn_wheel, pull_lever")
    s.add_argument("--rate-hz", type=positive_float, help="discretisation rate [Hz] (task default)")
    s.add_argument("--duration", type=float, help="duration [s] (task default)")
    s.add_argument("--objective", default="baseline", choices=["baseline", "none", "robust"])
    s.add_argument("--robust-formulation", choices=list(ROBUST_FORMULATIONS),
                   help="NLP 3: vertices (exact-robust: the exact SUF's certified bound) or paper (the paper's "
                        "linear response); default from config/solver.yaml")
    s.add_argument("--exact-floor-rounds", type=nonnegative_int, metavar="N",
                   help="NLP 3, vertices: up to N re-solves with exact cuts until the exact SUF is nowhere below the "
                        "baseline's (default from config/solver.yaml: nlp3.exact_floor_rounds)")
    s.add_argument("--base-offset", nargs=3, type=float, default=[0.0, 0.0, 0.0], metavar=("X", "Y", "YAW"),
                   help="robot start pose offset [m, m, deg] (the target stays put)")
    s.add_argument("--target", help="target pose in the world: x,y,z[,qx,qy,qz,qw] (task default)")
    s.add_argument("--params", help="extra task parameters as JSON, e.g. '{\"radius\": 0.12}'")
    s.add_argument("--solver", help="CasADi nlpsol plugin (default from config/solver.yaml)")
    s.add_argument("--quiet", action="store_true", help="no progress")
    s.add_argument("--verbose", action="store_true", help="a line per solver iteration instead of the progress line")
    s.add_argument("--library", nargs="?", const="", metavar="DB",
                   help="serve from the behaviour library when an entry matches (else warm-start from the nearest); "
                        "DB default from config/library.yaml")
    s.add_argument("--out", type=output_file, default="out/trajectory.npz")
    s.set_defaults(func=_cmd_plan)

    s = sub.add_parser("demo", help="the main job: the default mission (walk between the stations, do the tasks) into out/")
    s.add_argument("--out", type=output_dir, default="out")
    s.add_argument("--sim-rtf", type=positive_float, default=None, metavar="F",
                   help="pace the simulator at F x real time (a slow host on purpose); every task must still be done")
    s.set_defaults(func=_cmd_demo)

    s = sub.add_parser("bench", help="benchmarks that print figures")
    s.add_argument("what", choices=sorted(BENCHMARKS))
    s.add_argument("--json", action="store_true", help="one JSON object per line")
    s.add_argument("rest", nargs=argparse.REMAINDER)
    s.set_defaults(func=_cmd_bench)

    for name in COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        mod.register(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Bad input: one line on stderr and exit code 2; Ctrl-C: exit code 130; never a traceback for either."""
    # single-threaded OpenBLAS in IPOPT/MUMPS unless the caller chose: on two cores a second thread solves NLP 1 no
    # faster (50 Hz: 1.86-2.60 s against 1.86-2.53 s) for 1.3-1.9 s more CPU, taken from the simulator beside it
    # (read when the IPOPT plugin loads, at the first solve; the launcher sets it for its nodes)
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except UsageError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
