"""`roloma analyze FILE.npz`: the SUF of an existing trajectory (NLP Problem 2, paper Sec. 3.4.2, 4.4).

    roloma analyze out/wheel.npz                      # SUF at the end effector, summary on stdout
    roloma analyze out/wheel.npz --frame base --legs  # at the base, plus one profile per faulted leg
    roloma analyze out/wheel.npz --json               # exactly one JSON object on stdout
    roloma analyze out/wheel.npz --out out/suf        # suf.csv and suf.png

Progress goes to stderr. Exit codes: 0 done, 1 some mesh point could not be solved, 2 bad input
(missing or invalid file, unknown frame).
"""
from __future__ import annotations

import argparse
import sys


def register(subparsers) -> None:
    s = subparsers.add_parser("analyze", help="SUF (robustness) profile of a trajectory (.npz)",
                              description=__doc__.splitlines()[0])
    s.add_argument("file", help="trajectory written by `roloma plan` (.npz)")
    s.add_argument("--frame", help="frame the disturbance acts on (default: the end effector); "
                                   "any frame of the model, e.g. base, LF_KFE, j2s6s200_link_3")
    s.add_argument("--legs", action="store_true",
                   help="also the SUF with each leg unable to adapt (paper Fig. 5) and the weakest leg")
    s.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    s.add_argument("--out", help="directory for suf.csv and suf.png")
    s.add_argument("--solver", choices=["clarabel", "ipopt"], default="clarabel",
                   help="clarabel: one SOCP per mesh point (default); ipopt: the paper's single NLP")
    s.add_argument("--quiet", action="store_true", help="no progress on stderr")
    s.set_defaults(func=_cmd_analyze)


def _err(msg: str) -> int:
    print(f"error: {msg}", file=sys.stderr)
    return 2


class _BadInput(Exception):
    """A usage error (exit code 2); its message is printed after `error: `."""


def _cmd_analyze(args: argparse.Namespace) -> int:
    from pathlib import Path

    def progress(msg: str) -> None:
        if not args.quiet:
            print(f"[analyze] {msg}", file=sys.stderr, flush=True)

    path = Path(args.file)
    try:
        traj = _load_trajectory(path)
        from roloma_planner.model.robot import load_robot

        robot = load_robot()
        frame = args.frame or robot.ee_frame
        try:
            robot.frame_id(frame)
        except ValueError as e:
            raise _BadInput(str(e)) from None
        res, lf, elapsed = _solve_suf(args, robot, traj, frame, progress, path)
    except _BadInput as e:
        return _err(str(e))
    out = _result_dict(args, path, frame, traj.t.shape[0], res, lf, elapsed)
    if args.out:
        _write_outputs(args, path, frame, res, lf, out, progress)
    if args.json:
        import json

        print(json.dumps(out))
    else:
        _print_summary(args, path, frame, res, lf, out)
    failed = [k for k, s in enumerate(res.status) if s.startswith("solver")]
    if failed:
        print(f"error: the solver failed at {len(failed)} mesh points (first: {failed[0]}, "
              f"{res.status[failed[0]]})", file=sys.stderr)
        return 1
    return 0


def _load_trajectory(path):
    """The trajectory at `path` (a `Trajectory` with at least 2 mesh points); `_BadInput` with the reason
    if it is missing or not one."""
    if not path.exists():
        raise _BadInput(f"{path}: no such file")
    if not path.is_file():
        raise _BadInput(f"{path}: not a file")
    import zipfile

    from roloma_planner.trajectory import Trajectory

    if not zipfile.is_zipfile(path):
        raise _BadInput(f"{path}: not a roloma trajectory (not a .npz archive)")
    try:
        traj = Trajectory.load(path)
    except Exception as e:   # noqa: BLE001 - any unreadable input is a usage error, not a crash
        msg = str(e)
        raise _BadInput(msg if str(path) in msg else f"{path}: not a roloma trajectory ({msg})") from None
    if traj.t.shape[0] < 2:
        raise _BadInput(f"{path}: trajectory has fewer than 2 mesh points")
    return traj


def _solve_suf(args, robot, traj, frame: str, progress, path):
    """The SUF profile [N] at `frame` (and, with --legs, the leg-fault profiles): (result, leg faults or
    None, wall time [s]); `_BadInput` if the problem is refused."""
    import time

    from roloma_planner.nlp.robustness import leg_fault_profiles, suf_profile

    progress(f"{path}: {traj.t.shape[0]} mesh points over {traj.duration:.2f} s, disturbance at '{frame}', "
             f"solver {args.solver}")
    t0 = time.perf_counter()
    lf = None
    try:
        if args.legs:
            lf = leg_fault_profiles(robot, traj, frame, solver=args.solver,
                                    progress=lambda m: progress(f"solving with {m}"))
            res = lf.full
        else:
            res = suf_profile(robot, traj, frame, solver=args.solver)
    except ValueError as e:
        raise _BadInput(str(e)) from None
    elapsed = time.perf_counter() - t0
    progress(f"done in {elapsed:.3f} s")
    return res, lf, elapsed


def _result_dict(args, path, frame: str, M: int, res, lf, elapsed: float) -> dict:
    """The JSON object of `--json`: the profile (t [s], SUF [N]), its summary and, with --legs, the legs."""
    violated = int(sum(s == "violated" for s in res.status))
    out: dict = {
        "file": str(path), "frame": frame, "solver": args.solver, "n_points": M,
        "t": res.t.tolist(), "suf": res.suf.tolist(), "solve_s": res.solve_s,
        "suf_min": res.suf_min, "suf_mean": res.suf_mean, "suf_max": float(res.suf.max()),
        "binding": list(res.binding), "status": list(res.status), "violated_points": violated,
        "stats": res.stats,
    }
    if args.legs:
        out["legs"] = {leg: r.suf.tolist() for leg, r in lf.legs.items()}
        out["legs_summary"] = lf.summary()
        out["weakest_leg"] = lf.weakest_leg
        out["total_s"] = elapsed
    return out


def _write_outputs(args, path, frame: str, res, lf, out: dict, progress) -> None:
    """suf.csv and suf.png in --out; their paths go to `out["files"]`."""
    from pathlib import Path

    from roloma_planner.plots import plot_suf, write_suf_csv

    d = Path(args.out)
    legs = {leg: r.suf for leg, r in lf.legs.items()} if args.legs else None
    csv_path = write_suf_csv(d / "suf.csv", res.t, res.suf, res.binding, legs)
    profiles = {"full robot" if args.legs else f"SUF at {frame}": (res.t, res.suf)}
    for leg, s in (legs or {}).items():
        profiles[f"{leg} fault"] = (res.t, s)
    png = plot_suf(profiles, d / "suf.png", title=f"{path.name}: SUF at {frame}")
    out["files"] = [str(csv_path), str(png)]
    progress(f"wrote {csv_path} and {png}")


def _print_summary(args, path, frame: str, res, lf, out: dict) -> None:
    """The human-readable summary on stdout (without --json)."""
    from collections import Counter

    print(f"[analyze] {path.name}: SUF at {frame} over {out['n_points']} mesh points: min {res.suf_min:.2f} N, "
          f"mean {res.suf_mean:.2f} N, max {out['suf_max']:.2f} N ({args.solver}, {res.solve_s:.3f} s)")
    k = int(res.suf.argmin())
    print(f"[analyze] lowest at t = {res.t[k]:.2f} s, limited by {res.binding[k]}")
    top = ", ".join(f"{b} ({n})" for b, n in Counter(res.binding).most_common(4))
    print(f"[analyze] binding constraints: {top}")
    violated = out["violated_points"]
    if violated:
        print(f"[analyze] {violated} mesh points already violate a friction or torque limit (SUF 0)")
    if args.legs:
        for leg, r in lf.legs.items():
            print(f"[analyze]   {leg} fault: min {r.suf_min:.2f} N, mean {r.suf_mean:.2f} N")
        print(f"[analyze] weakest leg (largest SUF loss): {lf.weakest_leg}")
    for f in out.get("files", []):
        print(f"[analyze] wrote {f}")
