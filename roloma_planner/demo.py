"""`roloma demo` (what `make demo` runs): the whole system, headless, like a mission operator would.

1. `roloma launch --headless --record OUT/bag`: simulator (physics, 400 Hz controller, modes),
   planner and recorder on an isolated DDS domain;
2. the operator asks for `turn_wheel` (robust, NLP 3) and `pull_lever` (baseline, NLP 1); each is
   planned from the robot's current state and the props' motion-capture poses, then executed;
3. the system is stopped (the recording is finalised) and the recording alone is turned into a SUF
   plot, a replay report and an MP4 in OUT/.
"""
from __future__ import annotations

import json
import os
import signal
import sys
import time
from pathlib import Path


def run_demo(out: str | Path = "out", objective_wheel: str = "robust", objective_lever: str = "baseline") -> int:
    from .processes import ProcessGroup, isolated_ros_env
    from .ros.client import call_task
    from .ros.launch import system_domain

    out = Path(out)
    bag = out / "bag"
    if bag.exists():
        import shutil

        shutil.rmtree(bag)
    out.mkdir(parents=True, exist_ok=True)
    domain = system_domain()
    env = isolated_ros_env(domain)
    group = ProcessGroup(env, echo=sys.stdout)
    summary: dict = {"domain": domain}
    t0 = time.perf_counter()
    try:
        launcher = group.start("launch", [sys.executable, "-m", "roloma_planner.cli", "launch", "--headless",
                                          "--record", str(bag)])
        if not group.wait_for_line(launcher, "system ready", 300):
            print("[demo] the system did not start", file=sys.stderr)
            return 1
        for task, objective in (("turn_wheel", objective_wheel), ("pull_lever", objective_lever)):
            print(f"[demo] operator: {task} ({objective})", flush=True)
            res = call_task(task, objective=objective, wait=True, timeout=900, domain=domain)
            print(f"[demo] {task}: {json.dumps(res)}", flush=True)
            summary[task] = res
        os.killpg(launcher.popen.pid, signal.SIGINT)
        launcher.popen.wait(60)
    finally:
        group.stop(timeout=10.0)
    ok = all(summary.get(t, {}).get("success") for t in ("turn_wheel", "pull_lever"))
    if not (bag / "metadata.yaml").is_file():
        print("[demo] no recording was written", file=sys.stderr)
        return 1
    from .ros.replay import analyze, render

    summary["report"] = analyze(bag, out / "report.png")
    _plot_recorded_suf(bag, out / "suf.png")
    render(bag, out / "run.mp4")
    summary["wall_s"] = time.perf_counter() - t0
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=str))
    print(f"[demo] wrote {out}/: bag/ (rosbag2, MCAP), suf.png, report.png, run.mp4, summary.json")
    return 0 if ok else 1


def _plot_recorded_suf(bag: Path, path: Path) -> None:
    """SUF over time of every planned trajectory, from the recorded SufProfile messages."""
    from .plots import plot_suf
    from .ros.bag import read_messages

    profiles = {}
    plans = {m.trajectory_id: m.task for _, _, m in read_messages(bag, ["/roloma/planned_whole_body"])}
    for _, _, m in read_messages(bag, ["/roloma/suf"]):
        profiles[f"{plans.get(m.trajectory_id, '?')} ({m.trajectory_id})"] = (list(m.time), list(m.suf))
    plot_suf(profiles, path)
