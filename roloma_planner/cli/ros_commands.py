"""Subcommands of the running system: launch, call, joy, replay (heavy imports inside handlers)."""
from __future__ import annotations

import json
import sys

from roloma_planner.cli.args import UsageError, new_dir, output_file, parse_json_object, parse_pose, positive_float


def _launch(args) -> int:
    from roloma_planner.ros.launch import launch
    from roloma_planner.ros.settings import load_system_settings

    try:
        settings = load_system_settings(args.config)
    except (FileNotFoundError, ValueError) as e:
        raise UsageError(f"--config: {e}") from None
    sim_args = []
    for kv in args.sim_param or []:
        name, sep, value = kv.partition(":=")
        if not sep or not name.isidentifier() or not value:
            raise UsageError(f"--sim-param {kv!r}: expected NAME:=VALUE, e.g. layout:=facility")
        _check_sim_param(settings.simulator, name, value)
        sim_args += ["-p", f"{name}:={value}"]
    return launch(headless=args.headless, record=args.record, config=args.config, sim_rtf=args.sim_rtf,
                  sim_args=sim_args)


def _check_sim_param(sim, name: str, value: str) -> None:
    """A simulator node parameter given on the command line: a known name (config/system.yaml `simulator`), a value
    of its type and within its range (`SimulatorNode.RANGES`); UsageError otherwise."""
    import dataclasses
    import math

    kinds = {f.name: f.type for f in dataclasses.fields(sim)}
    if name not in kinds:
        raise UsageError(f"--sim-param {name}: not a simulator parameter (known: {', '.join(sorted(kinds))})")
    kind = kinds[name] if isinstance(kinds[name], str) else kinds[name].__name__
    if kind == "bool":
        if value.lower() not in ("true", "false"):
            raise UsageError(f"--sim-param {name}:={value}: expected true or false")
        return
    if kind in ("int", "float"):
        try:
            v = int(value) if kind == "int" else float(value)
        except ValueError:
            what = "a whole number" if kind == "int" else "a number"
            raise UsageError(f"--sim-param {name}:={value}: expected {what}") from None
        lo, hi = type(sim).RANGES.get(name, (-math.inf, math.inf))
        if not (math.isfinite(v) and lo <= v <= hi):
            raise UsageError(f"--sim-param {name}:={value}: outside {lo:g}..{hi:g}")
        return
    problem = dataclasses.replace(sim, **{name: value}).check()       # the schema's own checks (layout)
    if problem:
        raise UsageError(f"--sim-param {name}:={value}: {problem}")


def _call(args) -> int:
    from roloma_planner.system.progress import Progress
    from roloma_planner.ros.client import run_task
    from roloma_planner.tasks import TASKS

    if args.task not in TASKS:
        raise UsageError(f"unknown task '{args.task}' (available: {', '.join(sorted(TASKS))})")
    target = parse_pose(args.target)
    params = parse_json_object(args.params)
    bar = Progress(args.task)

    def feedback(fb) -> None:
        if fb.phase == "solving":
            bar.update("solving", None, f"iteration {fb.iteration}, constraint violation {fb.constraint_violation:.1e}")
        elif fb.phase == "executing":
            bar.update("executing", fb.progress)
        else:
            bar.update(fb.phase)

    try:
        res = run_task(args.task, target, args.objective, not args.no_execute, args.duration or 0.0,
                       args.rate_hz or 0.0, params, timeout=args.timeout, on_feedback=feedback)
    finally:
        bar.close()
    print(json.dumps(res))
    if res.get("cancelled"):
        print(f"{args.task}: cancelled: {res.get('reason') or 'stopped'}", file=sys.stderr)
        return 130
    o = res.get("outcome")
    if o is not None:
        if o.get("done"):
            print(f"{args.task}: done", file=sys.stderr)
        else:
            print(f"{args.task}: NOT done: {'; '.join(o.get('why_not') or ['?'])}", file=sys.stderr)
            return 1
    return 0 if res.get("success") else 1


def _joy(args) -> int:
    from roloma_planner.ros.client import joy, parse_joy_script

    if args.script:
        parse_joy_script(args.script)          # bad scripts are refused before anything is published
    return joy(args.script, args.rate_hz)


def _replay(args) -> int:
    from roloma_planner.ros.replay import main as replay_main

    return replay_main(args)


def register(sub) -> None:
    s = sub.add_parser("launch", help="start simulator, planner and recorder (isolated DDS domain)")
    s.add_argument("--headless", action="store_true", help="no viewer (offscreen rendering only)")
    s.add_argument("--record", type=new_dir, metavar="DIR", help="record every topic to this rosbag2/MCAP folder")
    s.add_argument("--config", default="system", help="system config (config/<name>.yaml or a path)")
    s.add_argument("--sim-rtf", type=float, default=None, metavar="F",
                   help="pace the simulator at F x real time (default: the config's simulator.real_time_factor); "
                        "F < 1 emulates a slow host: tasks run in simulated time and must still succeed")
    s.add_argument("--sim-param", action="append", metavar="NAME:=VALUE",
                   help="a simulator node parameter (config/system.yaml simulator), e.g. layout:=facility; repeatable")
    s.set_defaults(func=_launch)

    s = sub.add_parser("call", help="ask the running planner for a task (plans, then executes)")
    s.add_argument("task")
    s.add_argument("--target", help="target pose x,y,z[,qx,qy,qz,qw] in the world (default: motion capture)")
    s.add_argument("--objective", default="baseline", choices=["baseline", "robust", "none"])
    s.add_argument("--no-execute", action="store_true", help="plan only")
    s.add_argument("--duration", type=positive_float, help="[s] (task default)")
    s.add_argument("--rate-hz", type=positive_float, help="discretisation rate [Hz] (task default)")
    s.add_argument("--params", help="task parameters as JSON")
    s.add_argument("--wait", action="store_true",
                   help="(the default: the RunTask action always reports what the robot did; exit 1 if it was "
                        "not done; Ctrl-C cancels the solve or stops the robot, exit 130)")
    s.add_argument("--timeout", type=positive_float, default=600.0, help="[s, wall] give up waiting after this")
    s.set_defaults(func=_call)

    s = sub.add_parser("joy", help="send joystick commands from the keyboard or a script")
    s.add_argument("--script", help="e.g. 'vx=0.5:3;vx=0,yaw_rate=0.5:2' (axis=value,...:seconds;...)")
    s.add_argument("--rate-hz", type=positive_float, default=20.0, help="[Hz] Joy messages per second")
    s.set_defaults(func=_joy)

    s = sub.add_parser("replay", help="republish, render or analyse a recording")
    s.add_argument("log", help="rosbag2 folder")
    s.add_argument("--speed", type=positive_float, default=1.0, help="playback speed: recorded seconds per wall second (> 0)")
    s.add_argument("--topics", nargs="*", help="only these topics")
    s.add_argument("--render", type=output_file, metavar="OUT.mp4",
                   help="render the executed motions (autonomous mode) offscreen")
    s.add_argument("--all", action="store_true", help="with --render: the whole log, not only the motions")
    s.add_argument("--analyze", type=output_file, metavar="OUT.png", nargs="?", const="replay_report.png",
                   help="tracking error and SUF from the recorded trajectory, as a PNG report")
    s.add_argument("--publish", action="store_true", help="also republish when rendering or analysing")
    s.set_defaults(func=_replay)
