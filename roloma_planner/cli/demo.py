"""`roloma demo` (what `make demo` runs): the whole system, headless, like a mission operator would.

1. `roloma launch --headless --record OUT/bag`: simulator (physics, 400 Hz controller, modes),
   planner and recorder on an isolated DDS domain;
2. the operator asks for `turn_wheel` (robust, NLP 3) and `pull_lever` (baseline, NLP 1); each is
   planned from the robot's current state and the props' motion-capture poses, then executed;
3. the system is stopped (the recording is finalised) and the recording alone is turned into a SUF
   plot, a replay report and an MP4 in OUT/;
4. the verdict is what the robot did, read from the recording: each task's outcome as the simulator
   measured it and the planner judged it against the plan (/roloma/task_outcome: completed, prop motion
   achieved vs planned, grasp, fall, tracking error), cross-checked with the recorded prop angles.
   Exit code 1 if any task was not done. summary.json holds each outcome and the simulator's pace
   (simulated s per wall s, overall and while the planner solved).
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


def run_demo(out: str | Path = "out", objective_wheel: str = "robust", objective_lever: str = "baseline",
             sim_rtf: float | None = None) -> int:
    from roloma_planner.ros.launch import system_domain

    out = Path(out)
    bag = out / "bag"
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    out.mkdir(parents=True, exist_ok=True)
    domain = system_domain()
    summary: dict = {"domain": domain}
    t0 = time.perf_counter()
    tasks = (("turn_wheel", objective_wheel), ("pull_lever", objective_lever))
    if not _run_system(bag, domain, tasks, sim_rtf, summary):
        return 1
    if not (bag / "metadata.yaml").is_file():
        print("[demo] no recording was written", file=sys.stderr)
        return 1
    _report_recording(bag, out, summary, t0)
    return _verdict(summary)


@contextlib.contextmanager
def running_system(bag: Path, domain: int, sim_rtf: float | None = None, who: str = "demo", echo=None):
    """`roloma launch --headless --record bag` on `domain` (its output echoed to `echo`, default stdout); yields
    once it is ready (None if it did not start), then stops it with Ctrl-C (the recording is finalised) and cleans
    every process up."""
    from roloma_planner.system.processes import ProcessGroup, isolated_ros_env

    group = ProcessGroup(isolated_ros_env(domain), echo=echo or sys.stdout)
    try:
        argv = [sys.executable, "-m", "roloma_planner.cli.main", "launch", "--headless", "--record", str(bag)]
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


def _run_system(bag: Path, domain: int, tasks, sim_rtf: float | None, summary: dict) -> bool:
    """Launch the system recording to `bag`, ask for each (task, objective) and wait for its outcome
    (responses into `summary`), then stop it; False if it did not start."""
    from roloma_planner.ros.client import call_task

    with running_system(bag, domain, sim_rtf) as launcher:
        if launcher is None:
            return False
        for task, objective in tasks:
            print(f"[demo] operator: {task} ({objective})", flush=True)
            res = call_task(task, objective=objective, wait=True, timeout=900, domain=domain)
            print(f"[demo] {task}: {json.dumps(res)}", flush=True)
            summary[task] = res
    return True


def _report_recording(bag: Path, out: Path, summary: dict, t0: float) -> None:
    """From the recording alone: outcomes, replay report, SUF plot and MP4 in `out`, and summary.json
    (`t0`: perf_counter at the start [s])."""
    from roloma_planner.ros.replay import analyze, render

    summary["outcomes"] = recorded_outcomes(bag)
    summary["report"] = analyze(bag, out / "report.png")
    summary["sim_real_time_factor"] = summary["report"]["sim_real_time_factor"]
    _plot_recorded_suf(bag, out / "suf.png")
    render(bag, out / "run.mp4")
    summary["wall_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(f"[demo] wrote {out}/: bag/ (rosbag2, MCAP), suf.png, report.png, run.mp4, summary.json")
    pace = summary["sim_real_time_factor"]
    print(f"[demo] simulator pace: {pace.get('overall') or 0:.2f}x real time overall, "
          f"{pace.get('during_solves') or 0:.2f}x while the planner solved", flush=True)


def _verdict(summary: dict) -> int:
    """Print whether each task was done (as recorded); exit code 0 if all were, else 1."""
    failed = []
    for task in ("turn_wheel", "pull_lever"):
        res = summary.get(task, {})
        tid = res.get("trajectory_id", "")
        o = summary["outcomes"].get(tid)
        if not res.get("success"):
            failed.append(f"{task}: not planned/executed: {res.get('reason', '?')}")
        elif o is None:
            failed.append(f"{task}: no outcome in the recording")
        elif not o.get("done"):
            failed.append(f"{task}: NOT done: {'; '.join(o.get('why_not') or [])}")
        else:
            print(f"[demo] {task}: done (read from the recording): {_describe(o)}", flush=True)
    for f in failed:
        print(f"[demo] {f}", file=sys.stderr, flush=True)
    print("[demo] every task done" if not failed else f"[demo] FAILED: {len(failed)} task(s) not done", flush=True)
    return 0 if not failed else 1


def _describe(o: dict) -> str:
    parts = []
    if o.get("prop_motion_planned_deg") is not None:
        parts.append(f"prop {o['prop_motion_achieved_deg']:.1f} of {o['prop_motion_planned_deg']:.1f} deg")
    parts.append(f"grasped {o.get('grasped') or 'nothing'}")
    parts.append("fell" if o.get("fell") else "no fall")
    parts.append(f"tracking error max {o.get('tracking_error_max_rad', float('nan')):.3f} rad")
    parts.append(f"{o.get('late_samples', 0)} late and {o.get('missing_samples', 0)} missing samples")
    return ", ".join(parts)


def recorded_outcomes(bag: Path) -> dict:
    """trajectory id -> the judged task outcome recorded on /roloma/task_outcome, with the prop angles'
    range over the task from the recorded /roloma/prop_joints as an independent cross-check."""
    from roloma_planner.ros.bag import read_messages

    outcomes = {}
    props = []
    for topic, _, m in read_messages(bag, [T.task_outcome, T.prop_joints]):
        if topic == T.task_outcome:
            o = json.loads(m.data)
            outcomes[o["trajectory_id"]] = o
        else:
            props.append((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, dict(zip(m.name, m.position))))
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
