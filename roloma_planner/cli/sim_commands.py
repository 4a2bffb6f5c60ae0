"""`roloma` subcommands of the simulator: sim-run, push-test, drive, sim-node (registered by roloma_planner.cli.main).

Heavy imports (MuJoCo, Pinocchio, rclpy) happen inside the handlers so `roloma --help` stays fast.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from roloma_planner.cli.args import nonnegative_float, output_file, positive_float, positive_int


def _load_traj(path: str):
    from roloma_planner.trajectory import Trajectory

    return Trajectory.load(path)


def _cmd_sim_run(args: argparse.Namespace) -> int:
    try:
        traj = _load_traj(args.trajectory)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from roloma_sim.execute import execute_trajectory

    res = execute_trajectory(traj, props=not args.no_props, grasp=not args.no_grasp, realtime=args.realtime,
                             video=args.video, settle=args.settle, after=args.after)
    if args.json:
        print(json.dumps(res, default=float))
    else:
        print(f"[sim-run] {res['task']}: {'FELL' if res['fell'] else 'stayed upright'}, "
              f"EE tracking error max {res['ee_tracking_error_max_m'] * 100:.2f} cm "
              f"(rms {res['ee_tracking_error_rms_m'] * 100:.2f} cm)")
        o = res["outcome"]
        if res["prop"] and o.get("lift_planned_m") is not None:
            rise = o.get("lift_achieved_m")
            print(f"[sim-run] {res['prop']} rose " + (f"{rise * 100:.1f} cm" if rise is not None else "-")
                  + f" while held (planned {o['lift_planned_m'] * 100:.1f} cm); grasp: {res['grasp'].get('message', '')}")
        elif res["prop"]:
            planned = res["prop_angle_planned_rad"]
            print(f"[sim-run] {res['prop']} turned {math.degrees(res['prop_angle_change_rad']):.1f} deg"
                  + (f" (planned {math.degrees(planned):.1f} deg)" if planned is not None else "")
                  + f"; grasp: {res['grasp'].get('message', '')}")
        print(f"[sim-run] foot slip max {res['foot_slip_max_m'] * 1e3:.2f} mm (foot centres moved "
              f"{res['foot_displacement_max_m'] * 1e3:.1f} mm incl. rolling), base tilt max "
              f"{res['base_tilt_max_deg']:.2f} deg; mode at the end: {res['mode_final']}")
        print(f"[sim-run] {res['sim_time_s']:.2f} s simulated in {res['wall_time_s']:.2f} s"
              + (f" (x{res['real_time_factor']:.1f})" if res["real_time_factor"] else ""))
        if res["video"]:
            print(f"[sim-run] wrote {res['video']} ({res['video_frames']} frames)")
        o = res["outcome"]
        print(f"[sim-run] {res['task']}: " + ("done" if o["done"] else "NOT done: " + "; ".join(o["why_not"])))
    return 0 if res["done"] else 1


def _cmd_drive(args: argparse.Namespace) -> int:
    """A scripted operator drive in teleop (`roloma_sim.drive`): laps up and down the default layout's ramp, each with
    a square walked on the flat; prints what the robot did; exit 1 if a waypoint was not reached or it fell."""
    import time

    from roloma_sim.drive import STOP_S, drive, ramp_route
    from roloma_sim.simulator import Simulator

    route = ramp_route(args.laps, flat_loop=args.flat_loop)
    start = route[-1]                                   # the route ends where it starts
    sim = Simulator(task="turn_wheel", mode="teleop", start_pose=(start.x, start.y, start.yaw))
    sim.run(2.0)
    t0 = time.perf_counter()

    def progress(i, n, dist):
        if not args.json:
            print(f"[drive] waypoint {i}/{n}, {dist:.1f} m walked, sim {sim.t:.0f} s", file=sys.stderr, flush=True)

    rep = drive(sim, route, progress=progress)
    rep["wall_s"] = time.perf_counter() - t0
    if args.json:
        print(json.dumps(rep))
    else:
        print(f"[drive] {'ok' if rep['ok'] else 'NOT ok'}: {rep['distance_m']:.1f} m in {rep['sim_s']:.0f} s (sim), up the "
              f"ramp {rep['ramp_ascents']} times, {'FELL' if rep['fell'] else 'no fall'}; velocity error rms "
              f"{rep['velocity_error_rms']:.3f} m/s (max {rep['velocity_error_max']:.2f}), yaw rate error rms "
              f"{rep['yaw_rate_error_rms']:.3f} rad/s; foot slip max {100 * rep['foot_slip_max_m']:.1f} cm per 0.1 s, "
              f"{100 * rep['foot_slip_per_m']:.1f} cm per metre walked; base tilt max {rep['base_tilt_max_deg']:.1f} deg")
        stands = [lg for lg in rep["legs"] if lg["stand_creep_m"] is not None]
        if stands:
            print(f"[drive] stopping: the base travelled at most {100 * max(lg['stop_travel_m'] for lg in stands):.1f} cm "
                  f"in the {STOP_S:g} s after the zero command; standing (ramp and flat): crept at most "
                  f"{1e3 * max(lg['stand_creep_m'] for lg in stands):.1f} mm")
    return 0 if rep["ok"] else 1


def _cmd_push_test(args: argparse.Namespace) -> int:
    traj = None
    if args.trajectory:
        try:
            traj = _load_traj(args.trajectory)
        except ValueError as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
    from roloma_planner.system.progress import Progress
    from roloma_sim.push_test import format_table, run_push_test

    bar = Progress("push-test")
    try:
        rep = run_push_test(traj, frame=args.frame, directions=args.directions, vertical=args.vertical,
                            rate=args.ramp_n_per_s, max_force=args.max_force, ee_threshold=args.ee_threshold,
                            slip_threshold=args.slip_threshold, tilt_threshold_deg=args.tilt_threshold,
                            push_start=args.push_start, pose=args.pose,
                            progress=lambda i, n, r: bar.update("directions", i / n,
                                                                f"{i}/{n}, last survived {r.survived_n:.0f} N"))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    if args.json:
        print(json.dumps(rep, default=float))
    else:
        print(format_table(rep))
    return 0


def _cmd_sim_node(args: argparse.Namespace) -> int:
    from roloma_planner.ros.nodes.simulator import main

    return int(main(args.ros_args) or 0)


def register(subparsers) -> None:
    s = subparsers.add_parser("sim-run", help="execute a planned trajectory in the MuJoCo simulator (no ROS)")
    s.add_argument("trajectory", help="trajectory .npz from `roloma plan`")
    s.add_argument("--json", action="store_true", help="print one JSON object with the metrics")
    s.add_argument("--video", type=output_file, help="write an offscreen MP4 of the run")
    s.add_argument("--realtime", action="store_true", help="pace the simulation at real time")
    s.add_argument("--no-props", action="store_true", help="no task prop (free-space motion)")
    s.add_argument("--no-grasp", action="store_true", help="do not grasp the prop")
    s.add_argument("--settle", type=nonnegative_float, default=0.25,
                   help="[s] measured after the trajectory (default 0.25)")
    s.add_argument("--after", type=nonnegative_float, default=0.0,
                   help="[s] simulated afterwards (the task completes and the robot returns to teleop)")
    s.set_defaults(func=_cmd_sim_run)

    s = subparsers.add_parser("push-test", help="largest end-effector push survived per direction (simulator)")
    s.add_argument("--trajectory", help="push during this trajectory (.npz); default: a held standing pose")
    s.add_argument("--frame", help="site / body / Pinocchio frame pushed (default: the end effector)")
    s.add_argument("--directions", type=positive_int, default=8, help="horizontal directions (default 8)")
    s.add_argument("--vertical", action="store_true", help="also push up and down")
    s.add_argument("--ramp-n-per-s", type=positive_float, default=25.0, help="[N/s] force ramp (default 25)")
    s.add_argument("--max-force", type=positive_float, default=400.0, help="[N] stop a trial there (default 400)")
    s.add_argument("--ee-threshold", type=positive_float, default=0.10, help="[m] EE deviation counted as failure")
    s.add_argument("--slip-threshold", type=positive_float, default=0.01, help="[m] foot slip counted as failure")
    s.add_argument("--tilt-threshold", type=positive_float, default=10.0, help="[deg] base tilt counted as failure")
    s.add_argument("--push-start", type=nonnegative_float,
                   help="[s] trajectory time the ramp starts (default reach_time)")
    s.add_argument("--pose", default="standing", choices=["standing", "parked"], help="held pose: arm up or parked")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_push_test)

    s = subparsers.add_parser("drive", help="a scripted teleop drive up and down the ramp (simulator, no ROS)")
    s.add_argument("--laps", type=positive_int, default=10, help="laps up and down the ramp (default 10)")
    s.add_argument("--flat-loop", type=nonnegative_float, default=2.0,
                   help="[m] side of the square walked on the flat after each lap (default 2; 0: none)")
    s.add_argument("--json", action="store_true", help="print one JSON object")
    s.set_defaults(func=_cmd_drive)

    s = subparsers.add_parser("sim-node", help="run the ROS 2 simulator node (python -m roloma_planner.ros.nodes.simulator)")
    s.add_argument("ros_args", nargs=argparse.REMAINDER, help="e.g. --ros-args -p task:=pull_lever")
    s.set_defaults(func=_cmd_sim_node)
