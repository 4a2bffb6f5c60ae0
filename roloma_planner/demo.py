"""`roloma demo`: the main job, headless. Plans the wheel and lever tasks, checks them with
Pinocchio, and writes trajectories, pictures and videos into an output folder.
(Later stages run the whole ROS system; see README.)"""
from __future__ import annotations

import json
from pathlib import Path

from .planner import plan
from .robot import load_robot
from .verify import check_trajectory


def run_demo(out: str | Path = "out") -> int:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    robot = load_robot()
    from roloma_sim.render import render_mp4, render_png

    render_png(robot.q_standing, out / "standing.png")
    summary = {}
    for task in ("turn_wheel", "pull_lever"):
        print(f"[demo] planning {task} ...", flush=True)
        res = plan(task, progress=None)
        print(f"[demo] {task}: {res.status}, {res.iterations} iterations, {res.solve_time_s:.2f} s", flush=True)
        if not res.success:
            print(f"[demo] {task} failed: {res.reason}")
            return 1
        traj = res.trajectory
        chk = check_trajectory(robot, traj)
        traj.meta["checks"] = chk
        traj.save(out / f"{task}.npz")
        render_png(traj.q[len(traj.q) // 2], out / f"{task}.png")
        ref = traj.resample(30.0)
        render_mp4(ref["q"], out / f"{task}.mp4", fps=30)
        summary[task] = {"solve_s": res.solve_time_s, "iterations": res.iterations, "checks": chk}
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"[demo] wrote {out}/ (standing.png, <task>.npz/.png/.mp4, summary.json)")
    return 0
