"""The simulator's pace inside the running system: simulated seconds per wall second, overall and while
the planner solves (NLP 3), and where the simulator process's time goes.

Usage: roloma bench pace [--json] [-- --objective robust --sim-rtf 1.0]

Launches the headless system with a recording (as `make demo` does), asks for turn_wheel (robust:
NLP 3) and pull_lever (baseline), stops it, and reads from the recording: the pace from /clock against
the log's wall time (overall, during the planner's 'planning' status, per 10 s window), the simulator
loop's profile from its status (physics + control vs publishing, process CPU; 1.0 = one core), and each
task's outcome. As a calibration in the same run: the same simulator stepped alone in this process
(no ROS) as fast as it goes, standing in teleop: the headroom the host gives the physics today.
"""
from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, description, positive_float


def _calibration(seconds: float = 5.0) -> float:
    from roloma_sim.simulator import Simulator

    sim = Simulator(task="turn_wheel")
    sim.run(0.5)
    wall = sim.run(seconds)
    return seconds / wall


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="roloma bench pace", description=description(__doc__))
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.add_argument("--objective", default="robust", choices=["baseline", "robust"], help="for turn_wheel")
    p.add_argument("--sim-rtf", type=positive_float, default=1.0, help="the simulator's target pace")
    p.add_argument("--rate-hz", type=positive_float, default=None, help="planning rate [Hz] (default: the task's)")
    a = p.parse_args(argv)
    from roloma_planner.system.processes import ProcessGroup, isolated_ros_env, free_domain_id
    from roloma_planner.ros.bag import read_messages
    from roloma_planner.ros.client import call_task
    from roloma_planner.ros.replay import sim_pace

    calib_before = _calibration()
    domain = free_domain_id()
    bag = Path(tempfile.mkdtemp(prefix="roloma_pace_")) / "bag"
    group = ProcessGroup(isolated_ros_env(domain))
    results = {}
    try:
        launcher = group.start("launch", [sys.executable, "-m", "roloma_planner.cli.main", "launch", "--headless",
                                          "--record", str(bag), "--sim-rtf", str(a.sim_rtf)])
        if not group.wait_for_line(launcher, "system ready", 300):
            print("error: the system did not start", file=sys.stderr)
            return 1
        for task, objective in (("turn_wheel", a.objective), ("pull_lever", "baseline")):
            r = call_task(task, objective=objective, rate_hz=a.rate_hz or 0.0, wait=True, timeout=900, domain=domain)
            results[task] = {"done": r.get("executed"), "solve_time_s": r.get("solve_time_s"),
                             "why_not": (r.get("outcome") or {}).get("why_not")}
        import os
        import signal

        os.killpg(launcher.popen.pid, signal.SIGINT)
        launcher.popen.wait(60)
    finally:
        group.stop(timeout=10.0)
    calib_after = _calibration()
    pace = sim_pace(bag)
    loops, planning = [], []
    for topic, t, m in read_messages(bag, ["/roloma/sim/status", "/roloma/planner/status"]):
        d = json.loads(m.data)
        if topic == "/roloma/planner/status":
            planning.append((t * 1e-9, d.get("state") == "planning"))
        elif d.get("loop"):
            loops.append((t * 1e-9, d["loop"]))

    def solving(t: float) -> bool:
        state = False
        for ts, s in planning:
            if ts > t:
                break
            state = s
        return state

    def mean(rows, key):
        v = [r[key] for r in rows if key in r]
        return sum(v) / len(v) if v else None

    split = {name: [lp for t, lp in loops if solving(t) == flag] for name, flag in (("solving", True), ("idle", False))}
    out = {"benchmark": "pace", "target_rtf": a.sim_rtf, "objective": a.objective, "tasks": results,
           "pace": pace, "calibration_standalone_rtf": {"before": calib_before, "after": calib_after},
           "loop_profile": {k: {key: mean(v, key) for key in ("physics_and_control", "publishing", "process_cpu")}
                            for k, v in split.items()}}
    if a.json:
        emit(out)
        return 0
    print(f"simulator pace (target {a.sim_rtf:g}x): {pace['overall']:.2f}x overall over {pace['wall_s']:.0f} s, "
          f"{pace['during_solves'] or 0:.2f}x during {pace['solve_wall_s']:.0f} s of solves, "
          f"10 s windows {pace['window_min']:.2f}..{pace['window_max']:.2f}x")
    print(f"calibration: the same simulator alone, no ROS: {calib_before:.1f}x / {calib_after:.1f}x real time")
    for k, v in out["loop_profile"].items():
        print(f"  sim process while {k}: " + ", ".join(f"{key} {val:.2f}" for key, val in v.items() if val is not None))
    for task, r in results.items():
        print(f"  {task}: {'done' if r['done'] else 'NOT done ' + str(r['why_not'])}, solve {r['solve_time_s'] or 0:.1f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
