"""`roloma analyze FILE.npz`: the SUF of an existing trajectory: the paper's (NLP Problem 2, Sec. 3.4.2,
4.4: one linear response for every force, a lower bound) and the exact one (any response per force:
the largest ball of forces the robot resists, `roloma_planner.nlp.exact_suf`), side by side.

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

from roloma_planner.cli.args import description, output_dir


def register(subparsers) -> None:
    s = subparsers.add_parser("analyze", help="SUF (robustness) profile of a trajectory (.npz)",
                              description=description(__doc__))
    s.add_argument("file", help="trajectory written by `roloma plan` (.npz)")
    s.add_argument("--frame", help="frame the disturbance acts on (default: the end effector); "
                                   "any frame of the model, e.g. base, LF_KFE, j2s6s200_link_3")
    s.add_argument("--legs", action="store_true",
                   help="also the SUF with each leg unable to adapt (paper Fig. 5) and the weakest leg")
    s.add_argument("--json", action="store_true", help="print exactly one JSON object on stdout")
    s.add_argument("--out", type=output_dir, help="directory for suf.csv and suf.png")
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
        res, lf, exact, elapsed = _solve_suf(args, robot, traj, frame, progress, path)
    except _BadInput as e:
        return _err(str(e))
    out = _result_dict(args, path, frame, traj.t.shape[0], res, lf, exact, elapsed)
    out.update(_against_baseline(traj, frame, exact.suf))
    if args.out:
        _write_outputs(args, path, frame, res, lf, exact, out, progress)
    if args.json:
        import json

        print(json.dumps(out))
    else:
        _print_summary(args, path, frame, res, lf, exact, out)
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
    """The paper's SUF profile [N] at `frame` (and, with --legs, the leg-fault profiles) and the exact SUF:
    (result, leg faults or None, exact result, wall time [s]); `_BadInput` if the problem is refused."""
    import time

    from roloma_planner.nlp.exact_suf import exact_suf_profile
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
        progress(f"paper's SUF in {time.perf_counter() - t0:.3f} s; the exact SUF ...")
        exact = exact_suf_profile(robot, traj, frame)
        if lf is not None:
            exact.legs = {leg: exact_suf_profile(robot, traj, frame, exclude_legs=(leg,)) for leg in lf.legs}
    except ValueError as e:
        raise _BadInput(str(e)) from None
    elapsed = time.perf_counter() - t0
    progress(f"done in {elapsed:.3f} s (exact: {exact.solve_s:.3f} s, {exact.lps.mean():.1f} LPs per mesh point)")
    return res, lf, exact, elapsed


def _result_dict(args, path, frame: str, M: int, res, lf, exact, elapsed: float) -> dict:
    """The JSON object of `--json`: the profiles (t [s], the paper's SUF and the exact SUF [N], their ratio),
    summaries, the exact SUF's worst directions and binding constraints and, with --legs, the legs."""
    violated = int(sum(s == "violated" for s in res.status))
    out: dict = {
        "file": str(path), "frame": frame, "solver": args.solver, "n_points": M,
        "t": res.t.tolist(), "suf": res.suf.tolist(), "solve_s": res.solve_s,
        "suf_min": res.suf_min, "suf_mean": res.suf_mean, "suf_max": float(res.suf.max()),
        "binding": list(res.binding), "status": list(res.status), "violated_points": violated,
        "stats": res.stats,
        "suf_exact": exact.suf.tolist(), "suf_exact_min": exact.suf_min, "suf_exact_mean": exact.suf_mean,
        "suf_ratio": _ratio(res.suf, exact.suf).tolist(), "exact_direction": exact.direction.tolist(),
        "exact_binding": list(exact.binding), "exact_solve_s": exact.solve_s,
    }
    if args.legs:
        out["legs"] = {leg: r.suf.tolist() for leg, r in lf.legs.items()}
        out["legs_exact"] = {leg: r.suf.tolist() for leg, r in exact.legs.items()}
        out["legs_summary"] = lf.summary()
        out["weakest_leg"] = lf.weakest_leg
        out["total_s"] = elapsed
    return out


def _against_baseline(traj, frame: str, suf_exact) -> dict:
    """A robust plan's exact SUF against its baseline's, as measured when it was planned (`planner._exact_floor`:
    `meta["nlp3"]["baseline_suf_exact"]` [N], at the plan's SUF frame): {"baseline_suf_exact", "points_below_baseline",
    "baseline_suf_exact_mean"}, or {} for a plan without it or another frame."""
    import numpy as np

    from roloma_planner.planner import points_below_baseline

    nlp3 = traj.meta.get("nlp3", {})
    base = np.asarray(nlp3.get("baseline_suf_exact", ()), dtype=float)
    if nlp3.get("frame") != frame or base.shape != np.shape(suf_exact):
        return {}
    return {"baseline_suf_exact": base.tolist(), "baseline_suf_exact_mean": float(base.mean()),
            "points_below_baseline": points_below_baseline(suf_exact, base)}


def _ratio(paper, exact):
    """paper / exact per mesh point (1 where both are 0)."""
    import numpy as np

    return np.where(exact > 0, paper / np.where(exact > 0, exact, 1.0), 1.0)


def _write_outputs(args, path, frame: str, res, lf, exact, out: dict, progress) -> None:
    """suf.csv and suf.png in --out; their paths go to `out["files"]`."""
    from pathlib import Path

    from roloma_planner.plots import plot_suf, write_suf_csv

    d = Path(args.out)
    legs = {leg: r.suf for leg, r in lf.legs.items()} if args.legs else None
    csv_path = write_suf_csv(d / "suf.csv", res.t, res.suf, res.binding, legs,
                             {"suf_exact": exact.suf, "ratio": _ratio(res.suf, exact.suf),
                              "exact_binding": exact.binding,
                              **{f"suf_exact_{leg}": r.suf for leg, r in exact.legs.items()}})
    profiles = {"exact SUF": (exact.t, exact.suf),
                "paper's SUF (full robot)" if args.legs else "paper's SUF": (res.t, res.suf)}
    if "baseline_suf_exact" in out:
        profiles["baseline's exact SUF (when planned)"] = (exact.t, out["baseline_suf_exact"])
    for leg, s in (legs or {}).items():
        profiles[f"{leg} fault"] = (res.t, s)
    png = plot_suf(profiles, d / "suf.png", title=f"{path.name}: SUF at {frame}")
    out["files"] = [str(csv_path), str(png)]
    progress(f"wrote {csv_path} and {png}")


def _print_summary(args, path, frame: str, res, lf, exact, out: dict) -> None:
    """The human-readable summary on stdout (without --json)."""
    from collections import Counter

    import numpy as np

    print(f"[analyze] {path.name}: SUF at {frame} over {out['n_points']} mesh points:")
    print(f"[analyze]   exact:           min {exact.suf_min:7.2f} N, mean {exact.suf_mean:7.2f} N "
          f"({exact.solve_s:.3f} s)")
    print(f"[analyze]   paper's (bound): min {res.suf_min:7.2f} N, mean {res.suf_mean:7.2f} N, max "
          f"{out['suf_max']:.2f} N ({args.solver}, {res.solve_s:.3f} s); paper / exact: min "
          f"{min(out['suf_ratio']):.3f}, mean {float(np.mean(out['suf_ratio'])):.3f}")
    if "baseline_suf_exact" in out:
        b = out["baseline_suf_exact_mean"]
        print(f"[analyze]   baseline's exact (when planned): mean {b:7.2f} N; this plan "
              f"{100.0 * (exact.suf_mean / b - 1.0):+.1f} %, below it at {out['points_below_baseline']} mesh points")
    k = int(exact.suf.argmin())
    d = exact.direction[k]
    print(f"[analyze] exact lowest at t = {exact.t[k]:.2f} s, direction ({d[0]:+.2f}, {d[1]:+.2f}, {d[2]:+.2f}), "
          f"limited by {exact.binding[k]}")
    k = int(res.suf.argmin())
    print(f"[analyze] paper's lowest at t = {res.t[k]:.2f} s, limited by {res.binding[k]}")
    top = ", ".join(f"{b} ({n})" for b, n in Counter(res.binding).most_common(4))
    print(f"[analyze] binding constraints: {top}")
    violated = out["violated_points"]
    if violated:
        print(f"[analyze] {violated} mesh points already violate a friction or torque limit (SUF 0)")
    if args.legs:
        for leg, r in lf.legs.items():
            x = exact.legs[leg]
            print(f"[analyze]   {leg} fault: exact min {x.suf_min:.2f} N, mean {x.suf_mean:.2f} N; "
                  f"paper's min {r.suf_min:.2f} N, mean {r.suf_mean:.2f} N")
        print(f"[analyze] weakest leg (largest SUF loss): {lf.weakest_leg}")
    for f in out.get("files", []):
        print(f"[analyze] wrote {f}")
