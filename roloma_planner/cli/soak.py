"""`roloma soak`: the repeatability soak (paper Section 4.2: 30 minutes of wheel turns from wherever the operator
left the robot). One running system, recorded: each run walks the robot on /cmd_vel, as an operator would, to a
random pose near the wheel, plans turn_wheel from the robot's actual state, executes it (the robot then returns to
teleop and lets go of the wheel), and reads what the robot did from the simulator's outcome; then the next run.
The verdict is re-read from the recording."""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from roloma_planner.cli.args import UsageError, output_dir, positive_float, positive_int

# where the operator stops, around the stance the robot started from (its base frame): x, y [m], yaw [deg]
WALK_RANGE = (0.08, 0.08, 10.0)


def register(sub) -> None:
    s = sub.add_parser("soak", help="repeatability soak: walk, turn the wheel, repeat (one recorded running system)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--runs", type=positive_int, help="number of runs (default 5)")
    g.add_argument("--minutes", type=positive_float, help="run for this long [min, wall] instead")
    s.add_argument("--objective", default="robust", choices=["robust", "baseline"])
    s.add_argument("--rate-hz", type=positive_float, help="transcription rate [Hz] (task default)")
    s.add_argument("--seed", type=int, default=0, help="of the walking targets")
    s.add_argument("--out", type=output_dir, default="out/soak",
                   help="folder for the recording (bag/) and summary.json")
    s.add_argument("--json", action="store_true", help="one JSON object on stdout")
    s.set_defaults(func=_cmd_soak)


def _cmd_soak(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if (out / "bag").exists():
        raise UsageError(f"{out / 'bag'} exists: choose another --out or remove it")
    summary = soak(out, runs=args.runs or (None if args.minutes else 5), minutes=args.minutes,
                   objective=args.objective, rate_hz=args.rate_hz or 0.0, seed=args.seed,
                   echo=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"[soak] {summary['succeeded']} of {summary['runs']} runs done, {summary['falls']} falls, "
              f"{summary['grasp_failures']} grasp failures, solve time mean {summary['solve_time_mean_s'] or 0:.1f} s "
              f"(p95 {summary['solve_time_p95_s'] or 0:.1f} s), {summary['wall_s'] / 60:.1f} min; recording "
              f"{summary['bag']}")
        for when in ("processes_start", "processes_end"):
            print(f"[soak] {when[len('processes_'):]}: " + ", ".join(
                f"{p['name']} {p['rss_mb']:.0f} MiB {p['fds']} fds" for p in summary.get(when, {}).values()))
    return 0 if summary["ok"] else 1


def soak(out: Path, runs: int | None = 5, minutes: float | None = None, objective: str = "robust",
         rate_hz: float = 0.0, seed: int = 0, echo=None) -> dict:
    """Run the soak; returns the summary (also written to out/summary.json): per run the walking target and the
    pose reached, the planner's answer and the outcome the simulator measured; `ok` = the system started, every run
    was done, no fall, and the recording agrees."""
    import numpy as np

    from roloma_planner.cli.demo import recorded_outcomes, running_system
    from roloma_planner.ros.client import walk_to
    from roloma_planner.ros.launch import system_domain
    from roloma_planner.system.progress import Progress

    out.mkdir(parents=True, exist_ok=True)
    bag, domain = out / "bag", system_domain()
    rng = np.random.default_rng(seed)
    summary = {"bag": str(bag), "objective": objective, "seed": seed, "runs": 0, "done": 0, "falls": 0,
               "started": False, "results": []}
    t0 = time.monotonic()
    bar = Progress("soak")
    with running_system(bag, domain, who="soak", echo=echo) as launcher:
        if launcher is not None:
            summary["started"] = True
            summary["processes_start"] = process_usage(launcher.popen.pid)
            home = walk_to(0.0, 0.0, 0.0, timeout=0.0, domain=domain)["pose"]     # where it stands (no walking)
            i = 0
            while (runs is None or i < runs) and (minutes is None or time.monotonic() - t0 < 60 * minutes):
                dx, dy, dyaw = (rng.uniform(-r, r) for r in WALK_RANGE)
                c, s = math.cos(home[2]), math.sin(home[2])
                goal = (home[0] + c * dx - s * dy, home[1] + s * dx + c * dy, home[2] + math.radians(dyaw))
                fraction = None if runs is None else i / runs
                bar.update(f"run {i + 1}", fraction, "walking")
                walk = walk_to(*goal, domain=domain)
                bar.update(f"run {i + 1}", fraction, "planning and turning the wheel")
                run = _turn_wheel(i + 1, goal, walk, objective, rate_hz, domain)
                summary["results"].append(run)
                summary["runs"] += 1
                summary["done"] += int(run["done"])
                summary["falls"] += int(run["fell"])
                bar.log(f"[soak] run {i + 1}: walked to {_pose(walk['pose'])} (target {_pose(goal)}), turn_wheel "
                        + ("done" if run["done"] else f"NOT done: {run['reason'] or run['outcome'].get('why_not', '?')}"),
                        sys.stderr)
                i += 1
                if run["fell"]:
                    break
                time.sleep(2.0)            # the arm parks after the release; the planner also waits for rest
            summary["processes_end"] = process_usage(launcher.popen.pid)
    bar.close()
    summary["wall_s"] = time.monotonic() - t0
    recorded = recorded_outcomes(bag) if (bag / "metadata.yaml").is_file() else {}
    for run in summary["results"]:               # what the recording says the robot did, independently
        o = recorded.get(run["trajectory_id"], {})
        turned = (o.get("recorded_prop_range_deg") or {}).get("wheel_hinge", 0.0)
        run["recorded"] = {"done": bool(o.get("done")), "fell": bool(o.get("fell")), "wheel_turned_deg": turned}
    summary["recorded_done"] = sum(r["recorded"]["done"] and r["recorded"]["wheel_turned_deg"] >= 330.0
                                   for r in summary["results"])
    _figures(summary)
    summary["ok"] = bool(summary["started"] and summary["runs"] and summary["done"] == summary["runs"]
                         and summary["recorded_done"] == summary["runs"] and summary["falls"] == 0)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=str))
    return summary


def _figures(summary: dict) -> None:
    """The soak's figures of merit (issue 16's keys) from its runs: succeeded (done as measured and as recorded),
    grasp failures, solve time mean and p95 [s], the wheel's recorded turn per run [deg], the largest tracking error
    [rad], the simulated time of the executions [s]."""
    import numpy as np

    res = summary["results"]
    solve = np.array([r["solve_time_s"] for r in res if r.get("solve_time_s") is not None], dtype=float)
    summary["succeeded"] = summary["recorded_done"]
    summary["grasp_failures"] = sum(1 for r in res if r["success"] and r["outcome"].get("grasped") != "wheel")
    summary["solve_time_mean_s"] = float(solve.mean()) if solve.size else None
    summary["solve_time_p95_s"] = float(np.percentile(solve, 95)) if solve.size else None
    summary["wheel_turned_deg"] = [round(r["recorded"]["wheel_turned_deg"], 1) for r in res]
    errs = [r["outcome"].get("tracking_error_max_rad") for r in res if r["outcome"].get("tracking_error_max_rad")]
    summary["tracking_error_max_rad"] = max(errs) if errs else None
    summary["executed_sim_s"] = sum(float(r["outcome"].get("sim_time_end_s", 0.0))
                                    - float(r["outcome"].get("sim_time_start_s", 0.0)) for r in res)


def process_usage(root_pid: int) -> dict:
    """{pid: {"name", "rss_mb", "fds"}} of `root_pid` and its descendants (Linux /proc): resident memory [MiB] and
    open file descriptors, to catch leaks over a long run. The name is the module a `python -m` process runs."""
    procs = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            procs[int(d.name)] = ppid
        except (OSError, ValueError, IndexError):
            continue
    family, grew = {root_pid}, True
    while grew:
        new = {p for p, pp in procs.items() if pp in family and p not in family}
        family |= new
        grew = bool(new)
    out = {}
    for pid in sorted(family):
        d = Path("/proc") / str(pid)
        try:
            argv = (d / "cmdline").read_bytes().split(b"\0")
            status = (d / "status").read_text()
            rss = next((int(ln.split()[1]) for ln in status.splitlines() if ln.startswith("VmRSS:")), 0)
            fds = len(list((d / "fd").iterdir()))
        except OSError:
            continue
        args = [a.decode(errors="replace") for a in argv if a]
        name = args[args.index("-m") + 1] if "-m" in args and args.index("-m") + 1 < len(args) else \
            (Path(args[0]).name if args else "?")
        out[str(pid)] = {"name": name, "rss_mb": round(rss / 1024.0, 1), "fds": fds}
    return out


def _turn_wheel(n: int, goal, walk: dict, objective: str, rate_hz: float, domain: int) -> dict:
    """Run n: turn_wheel planned from where the walk left the robot, executed, judged by the simulator."""
    from roloma_planner.ros.client import call_task

    res = call_task("turn_wheel", objective=objective, rate_hz=rate_hz, wait=True, timeout=900, domain=domain)
    o = res.get("outcome") or {}
    return {"run": n, "walk_target": [round(v, 4) for v in goal], "walk": walk, "success": bool(res.get("success")),
            "reason": res.get("reason", ""), "trajectory_id": res.get("trajectory_id", ""),
            "solve_time_s": res.get("solve_time_s"), "suf_exact_mean": res.get("suf_exact_mean"),
            "done": bool(o.get("done")), "fell": bool(o.get("fell")), "outcome": o}


def _pose(p) -> str:
    return "?" if p is None else f"({p[0]:+.3f} m, {p[1]:+.3f} m, {math.degrees(p[2]):+.1f} deg)"
