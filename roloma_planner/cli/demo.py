"""`roloma demo` (what `make demo` runs): the default mission (config/missions/facility.yaml) on the whole system,
headless, as the paper's operator ran it: turn the wheel, walk to the lever and pull it, walk up the ramp and push
the gate open, walk to the object and pick it up, walk back (`roloma_planner.cli.mission`).

Every leg is judged from the robot (the pose it reached, the prop angle against the plan, the object's rise, no
fall) and the task legs again from the recording alone; OUT/ holds the recording (bag/, rosbag2 + MCAP), the
mission's video (mission.mp4), the recorded SUF plot (suf.png), a replay report (report.png) and summary.json (every
leg's outcome, the simulator's pace). Exit code 1 if any leg failed.
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import sys
import time
from pathlib import Path
from roloma_planner.ros import names

T = names.topics()            # topic names: config/system.yaml


def run_demo(out: str | Path = "out", sim_rtf: float | None = None) -> int:
    """The default mission into `out`; 0 if every leg was done."""
    from roloma_planner.cli.mission import run_mission
    from roloma_planner.mission import load_mission
    from roloma_planner.ros.replay import analyze

    out = Path(out)
    t0 = time.perf_counter()
    summary = run_mission(load_mission(), out, sim_rtf=sim_rtf)
    bag = out / "bag"
    if not (bag / "metadata.yaml").is_file():
        print("[demo] no recording was written", file=sys.stderr)
        return 1
    summary["report"] = analyze(bag, out / "report.png")
    summary["sim_real_time_factor"] = summary["report"]["sim_real_time_factor"]
    _plot_recorded_suf(bag, out / "suf.png")
    summary["wall_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    pace = summary["sim_real_time_factor"]
    print(f"[demo] wrote {out}/: bag/ (rosbag2, MCAP), mission.mp4, suf.png, report.png, summary.json; simulator pace "
          f"{pace.get('overall') or 0:.2f}x real time overall, {pace.get('during_solves') or 0:.2f}x while the planner "
          "solved", flush=True)
    for leg in summary["legs"]:
        print(f"[demo] {leg['name']}: {'done' if leg['ok'] else 'FAILED'}: {leg['measured']}"
              + (f" (recorded: {_recorded(leg['recorded'])})" if leg.get("recorded") else ""), flush=True)
    print("[demo] every leg done" if summary["ok"] else "[demo] FAILED: not every leg was done", flush=True)
    return 0 if summary["ok"] else 1


def _recorded(r: dict) -> str:
    parts = ["done" if r.get("done") else "not done"]
    for joint, deg in (r.get("prop_range_deg") or {}).items():
        parts.append(f"{joint} moved {deg:.1f} deg")
    if r.get("height_range_m") is not None:
        parts.append(f"rose {100 * r['height_range_m']:.1f} cm")
    return ", ".join(parts)


@contextlib.contextmanager
def running_system(bag: Path, domain: int, sim_rtf: float | None = None, who: str = "demo", echo=None,
                   sim_params: dict | None = None):
    """`roloma launch --headless --record bag` on `domain` (its output echoed to `echo`, default stdout; simulator
    parameters `sim_params`, e.g. {"layout": "facility"}); yields once it is ready (None if it did not start), then
    stops it with Ctrl-C (the recording is finalised) and cleans every process up."""
    from roloma_planner.system.processes import ProcessGroup, isolated_ros_env

    group = ProcessGroup(isolated_ros_env(domain), echo=echo or sys.stdout)
    try:
        argv = [sys.executable, "-m", "roloma_planner.cli.main", "launch", "--headless", "--record", str(bag)]
        for name, value in (sim_params or {}).items():
            argv += ["--sim-param", f"{name}:={value}"]
        launcher = group.start("launch", argv + (["--sim-rtf", str(sim_rtf)] if sim_rtf else []))
        if not group.wait_for_line(launcher, "system ready", 300):
            print(f"[{who}] the system did not start", file=sys.stderr)
            yield None
            return
        yield launcher
        os.killpg(launcher.popen.pid, signal.SIGINT)
        launcher.popen.wait(60)
    finally:
        group.stop(timeout=10.0)


def recorded_outcomes(bag: Path) -> dict:
    """trajectory id -> the judged task outcome recorded on /roloma/task_outcome, with the prop angles'
    range over the task from the recorded /roloma/prop_joints as an independent cross-check."""
    from roloma_msgs_py.convert import time_from_msg
    from roloma_planner.ros.bag import read_messages

    outcomes = {}
    props = []
    for topic, _, m in read_messages(bag, [T.task_outcome, T.prop_joints]):
        if topic == T.task_outcome:
            o = json.loads(m.data)
            outcomes[o["trajectory_id"]] = o
        else:
            props.append((time_from_msg(m.header.stamp), dict(zip(m.name, m.position))))
    for o in outcomes.values():
        joint = o.get("prop_joint")                   # "" for a task without a prop: nothing to cross-check
        a, b = o.get("sim_time_start_s"), o.get("sim_time_end_s")
        sel = [p[joint] for t, p in props if joint and a is not None and a <= t <= b and joint in p]
        if sel:
            o["recorded_prop_range_deg"] = {joint: math.degrees(max(sel) - min(sel))}
    return outcomes


def _plot_recorded_suf(bag: Path, path: Path) -> None:
    """SUF over time of every planned trajectory, from the recorded SufProfile messages."""
    from roloma_planner.plots import plot_suf
    from roloma_planner.ros.bag import read_messages

    profiles, dashed = {}, set()
    plans = {m.trajectory_id: m.task for _, _, m in read_messages(bag, [T.whole_body_trajectory])}
    for _, _, m in read_messages(bag, [T.suf]):
        name = f"{plans.get(m.trajectory_id, '?')} ({m.trajectory_id})"
        if len(m.suf_exact):
            profiles[f"{name} exact"] = (list(m.time), list(m.suf_exact))
        profiles[f"{name} paper's"] = (list(m.time), list(m.suf))
        dashed.add(f"{name} paper's")
    plot_suf(profiles, path, title="SUF: exact (solid) and the paper's bound (dashed)", dashed=dashed)
