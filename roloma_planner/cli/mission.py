"""`roloma mission [FILE.yaml]` (and `make demo`): a mission as the operator runs it on the running system.

1. `roloma launch --headless --record OUT/bag` with the simulator's facility layout (config/facility.yaml) and the
   robot standing at the mission's start;
2. each leg in turn: a walk is the operator's velocity stick on /cmd_vel closed on /odom through its waypoints
   (`roloma_planner.ros.client.walk_to`); a task is a service call, planned from wherever the robot stopped to the
   prop's motion-capture pose, then executed;
3. each leg is judged from the robot: a walk by the pose reached (odometry) and no fall, a task by what the simulator
   measured (prop angle against the plan, grasp, the object's rise, no fall) and again from the recording alone
   (/roloma/prop_joints hinge angles, the object's motion-capture height);
4. the system is stopped (the recording finalised); a video of the whole mission (a 4x time-lapse, mission.mp4) and
   summary.json in OUT/.

`--json` prints one JSON object {ok, legs: [{name, kind, ok, ...measured}], wall_s, ...}; the exit code is 1 if any
leg failed, 2 for a bad mission file or argument. A fall ends the mission (the legs after it are not run).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from roloma_planner.cli.args import UsageError, description, output_dir, positive_int

WALK_TIMEOUT_S = (120.0, 40.0)     # [s, simulated] a waypoint's time limit: base + per metre (walk_to counts the
                                   # simulator's time: a slow host walks the same walk, only slower)
VIDEO_FPS, VIDEO_SPEEDUP = 10.0, 4.0   # the mission's video: a 4x time-lapse at 10 frames per second


def register(sub) -> None:
    s = sub.add_parser("mission", help="run a mission: walk between stations and do the tasks (the running system)",
                       description=description(__doc__))
    s.add_argument("file", nargs="?", help="mission YAML (default config/missions/facility.yaml)")
    s.add_argument("--out", type=output_dir, default="out/mission",
                   help="output directory (recording, video, summary.json)")
    s.add_argument("--legs", type=positive_int, help="run only the first N legs (a shortened mission)")
    s.add_argument("--no-video", action="store_true", help="do not render the video")
    s.add_argument("--sim-rtf", type=float, help="pace the simulator at F x real time (default: the config's)")
    s.add_argument("--json", action="store_true", help="print one JSON object (progress goes to stderr)")
    s.set_defaults(func=_cmd_mission)


def _cmd_mission(args: argparse.Namespace) -> int:
    from roloma_planner.mission import load_mission

    try:
        mission = load_mission(args.file)
    except (FileNotFoundError, ValueError) as e:
        raise UsageError(str(e)) from None
    if args.sim_rtf is not None and not 0.01 <= args.sim_rtf <= 100.0:
        raise UsageError(f"--sim-rtf {args.sim_rtf} outside 0.01..100")
    summary = run_mission(mission, Path(args.out), legs=args.legs, video=not args.no_video, sim_rtf=args.sim_rtf,
                          echo=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(summary, default=str))
    return 0 if summary["ok"] else 1


def run_mission(mission, out: Path, legs: int | None = None, video: bool = True, sim_rtf: float | None = None,
                echo=None) -> dict:
    """Run `mission` (a `roloma_planner.mission.Mission`); returns the summary (also OUT/summary.json)."""
    from roloma_planner.cli.demo import running_system
    from roloma_planner.ros.launch import system_domain

    echo = echo or sys.stdout
    out.mkdir(parents=True, exist_ok=True)
    bag = out / "bag"
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    x0, y0, yaw0 = mission.start
    sim_params = {"layout": "facility", "start_x": x0, "start_y": y0, "start_yaw_deg": yaw0}
    todo = mission.legs[:legs] if legs else mission.legs
    summary = {"mission": mission.description, "bag": str(bag), "legs": [], "ok": False, "started": False}
    t0 = time.monotonic()
    domain = system_domain()
    with running_system(bag, domain, sim_rtf, who="mission", echo=echo, sim_params=sim_params) as launcher:
        if launcher is not None:
            summary["started"] = True
            for i, leg in enumerate(todo):
                print(f"[mission] leg {i + 1}/{len(todo)}: {leg.name}", file=echo, flush=True)
                res = _walk(mission, leg, domain) if leg.kind == "walk" else _task(leg, domain)
                summary["legs"].append(res)
                print(f"[mission] leg {i + 1}/{len(todo)}: {leg.name}: {'ok' if res['ok'] else 'FAILED'} "
                      f"({res['measured']})", file=echo, flush=True)
                if res.get("fell"):
                    break
    summary["wall_s"] = time.monotonic() - t0
    if (bag / "metadata.yaml").is_file():
        _from_recording(bag, summary)
        if video:
            _video(bag, out / "mission.mp4", summary, echo)
    summary["ok"] = bool(summary["started"] and len(summary["legs"]) == len(todo)
                         and all(lg["ok"] for lg in summary["legs"]))
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    print(f"[mission] {'every leg done' if summary['ok'] else 'FAILED'}: "
          + "; ".join(f"{lg['name']}: {'ok' if lg['ok'] else 'failed'}" for lg in summary["legs"])
          + f" ({summary['wall_s']:.0f} s wall); wrote {out}/summary.json", file=echo, flush=True)
    return summary


def _walk(mission, leg, domain: int) -> dict:
    """Walk the leg's waypoints with the operator's stick; judged by the odometry's pose and no fall."""
    from roloma_planner.ros.client import walk_to

    tol = (float(mission.walk_tolerance[0]), math.radians(float(mission.walk_tolerance[1])))
    reached, last, fell = [], None, False
    for x, y, yaw in leg.walk:
        dist = math.hypot(x - last[0], y - last[1]) if last else 5.0
        w = walk_to(x, y, math.radians(yaw), tolerance=tol, limits=tuple(mission.walk_limits),
                    face_beyond=None if leg.facing is False else 0.3,
                    timeout=WALK_TIMEOUT_S[0] + WALK_TIMEOUT_S[1] * dist, domain=domain)
        reached.append(w)
        last = w.get("pose") or last
        fell = fell or bool(w.get("fell"))
        if not w["reached"]:
            break
    ok = len(reached) == len(leg.walk) and all(w["reached"] for w in reached) and not fell
    end = reached[-1]
    err = end.get("error") or [math.nan, math.nan]
    return {"name": leg.name, "kind": "walk", "ok": ok, "fell": fell, "pose": end.get("pose"),
            "error_m": err[0], "error_deg": math.degrees(err[1]), "waypoints_reached": sum(w["reached"] for w in reached),
            "measured": f"pose error {100 * err[0]:.1f} cm, {math.degrees(err[1]):.1f} deg"
                        + (", FELL" if fell else "") + ("" if ok else f", {end.get('why') or 'not reached'}")}


def _task(leg, domain: int) -> dict:
    """Ask for the task and wait for what the robot did (the simulator's measured outcome, judged by the planner)."""
    from roloma_planner.ros.client import call_task

    res = call_task(leg.task, objective=leg.objective or "baseline", rate_hz=leg.rate_hz or 0.0, wait=True,
                    timeout=900, domain=domain)
    o = res.get("outcome") or {}
    ok = bool(res.get("success") and o.get("done"))
    parts = []
    if o.get("prop_motion_planned_deg") is not None:
        parts.append(f"{o.get('prop') or 'prop'} {o.get('prop_motion_achieved_deg', 0.0):.1f} of "
                     f"{o['prop_motion_planned_deg']:.1f} deg")
    if o.get("lift_planned_m") is not None:
        parts.append(f"{o.get('prop')} rose {100 * (o.get('lift_achieved_m') or 0.0):.1f} of "
                     f"{100 * o['lift_planned_m']:.1f} cm")
    parts.append(f"grasped {o.get('grasped') or 'nothing'}")
    parts.append("FELL" if o.get("fell") else "no fall")
    if not ok:
        parts.append("; ".join(o.get("why_not") or [res.get("reason") or "not planned"]))
    return {"name": leg.name, "kind": "task", "task": leg.task, "ok": ok, "fell": bool(o.get("fell")),
            "trajectory_id": res.get("trajectory_id", ""), "solve_time_s": res.get("solve_time_s"),
            "outcome": o, "measured": ", ".join(parts)}


def _from_recording(bag: Path, summary: dict) -> None:
    """Each task leg's outcome as recorded (/roloma/task_outcome) with the prop's hinge range from the recorded
    /roloma/prop_joints and, for a lift, the object's recorded motion-capture height range over the task."""
    from roloma_planner.cli.demo import recorded_outcomes
    from roloma_planner.ros import names
    from roloma_msgs_py.convert import time_from_msg
    from roloma_planner.ros.bag import read_messages

    T = names.topics()
    recorded = recorded_outcomes(bag)
    heights = {}
    for leg in summary["legs"]:
        o = leg.get("outcome") or {}
        if leg["kind"] != "task" or not o.get("prop"):
            continue
        r = recorded.get(leg["trajectory_id"], {})
        leg["recorded"] = {"done": bool(r.get("done")), "prop_range_deg": r.get("recorded_prop_range_deg")}
        if o.get("lift_planned_m") is not None:
            prop = o["prop"]
            if prop not in heights:
                heights[prop] = [(time_from_msg(m.header.stamp), m.pose.position.z)
                                 for _, _, m in read_messages(bag, [T.mocap.format(prop=prop)])]
            a, b = o.get("sim_time_start_s"), o.get("sim_time_end_s")
            z = [h for t, h in heights[prop] if a is not None and a <= t <= b]
            leg["recorded"]["height_range_m"] = (max(z) - min(z)) if z else None
        leg["ok"] = leg["ok"] and leg["recorded"]["done"]


def _video(bag: Path, path: Path, summary: dict, echo) -> None:
    """The whole mission rendered from the recording as a time-lapse (the facility's props, the object at its
    recorded pose)."""
    from roloma_planner.model.robot import load_robot
    from roloma_planner.ros.replay import render
    from roloma_sim.props import facility_layout

    try:
        render(bag, path, fps=VIDEO_FPS, motions_only=False, placements=facility_layout(load_robot()),
               speedup=VIDEO_SPEEDUP)
        summary["video"] = str(path)
    except (ValueError, RuntimeError, OSError) as e:       # no video is not a failed mission: say so
        summary["video"] = None
        print(f"[mission] no video: {e}", file=echo, flush=True)
