"""`roloma library build|stats`: the behaviour library (roloma_planner/library)."""
from __future__ import annotations

import argparse
import json
import math

from roloma_planner.cli.args import UsageError, nonnegative_int, parse_json_object, positive_int


def register(sub) -> None:
    lib = sub.add_parser("library", help="precomputed plans over robot-to-prop poses (build, stats)")
    lsub = lib.add_subparsers(dest="library_command", metavar="build|stats", required=True)

    s = lsub.add_parser("build", help="plan a task over many start poses into the library database")
    s.add_argument("task", help="task name, e.g. turn_wheel")
    s.add_argument("--poses", required=True, help="random:N, grid:NX,NY,NYAW or list:x,y,yaw;... (start offsets "
                                                  "[m, m, deg] within config/library.yaml's ranges)")
    s.add_argument("--seed", type=int, default=0, help="seed of random:N")
    s.add_argument("--objective", choices=["robust", "baseline"], help="default from config/library.yaml")
    s.add_argument("--params", help="task parameters as JSON (every entry uses them)")
    s.add_argument("--exact-floor-rounds", type=nonnegative_int, metavar="N",
                   help="robust: up to N re-solves per plan with exact cuts, so that its exact SUF is nowhere below "
                        "the baseline's (default from config/library.yaml)")
    s.add_argument("--workers", type=positive_int, help="worker processes (default from config/library.yaml)")
    s.add_argument("--ray", metavar="ADDRESS", help="run the plans on a Ray cluster ('local': a local instance "
                                                    "with --workers CPUs; else ray.init's address)")
    s.add_argument("--db", help="SQLite file (default from config/library.yaml, else the user's data folder)")
    s.add_argument("--json", action="store_true", help="the summary as one JSON object")
    s.set_defaults(func=_cmd_build)

    s = lsub.add_parser("stats", help="entries per task, the SUF over poses, failures, a PNG map")
    s.add_argument("--db", help="SQLite file (default as for build)")
    s.add_argument("--task", help="only this task")
    s.add_argument("--png", help="write the SUF map over the start poses here")
    s.add_argument("--json", action="store_true", help="one JSON object")
    s.set_defaults(func=_cmd_stats)


def _cmd_build(args: argparse.Namespace) -> int:
    from roloma_planner.library.build import build, poses_from_spec
    from roloma_planner.library.store import library_path
    from roloma_planner.system.progress import Progress

    try:
        poses = poses_from_spec(args.poses, args.seed)
    except ValueError as e:
        raise UsageError(str(e)) from None
    params = parse_json_object(args.params)
    bar = Progress(f"library {args.task}")

    def progress(done: int, total: int, eta_s: float) -> None:
        bar.update("planning", done / max(total, 1), f"{done} of {total}, ETA {_duration(eta_s)}")

    try:
        summary = build(args.task, poses, db=library_path(args.db), objective=args.objective, params=params,
                        workers=args.workers, ray_address=args.ray, progress=progress,
                        exact_floor_rounds=args.exact_floor_rounds)
    except ValueError as e:               # unknown task, bad parameter
        bar.close()
        raise UsageError(str(e)) from None
    bar.close()
    out = summary.as_dict()
    out["db"] = str(library_path(args.db))
    if args.json:
        print(json.dumps(out))
    else:
        print(f"[library] {args.task}: {summary.planned} planned ({summary.failed} failed), {summary.skipped} already "
              f"in {out['db']}, {summary.wall_s:.1f} s with {summary.workers} worker(s) ({summary.engine}): "
              f"{summary.plans_per_hour:.0f} plans per hour" + (" -- interrupted" if summary.interrupted else ""))
    return 130 if summary.interrupted else 0


def _duration(s: float) -> str:
    if not math.isfinite(s):
        return "?"
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.0f} min"


def library_stats(lib, task: str | None = None) -> dict:
    """Entries per task and objective, the SUF distribution over poses, the failed poses; robust entries built with
    the exact floor: how many were checked against their baseline's exact SUF and how many have points below."""
    import numpy as np

    out = {"db": str(lib.path), "entries": 0, "failed": 0, "tasks": {}, "failed_poses": []}
    for e in lib.entries(task):
        out["entries"] += 1
        t = out["tasks"].setdefault(f"{e.task} ({e.objective})", {"entries": 0, "failed": 0, "suf_mean": [],
                                                                   "suf_exact_mean": [], "exact_floor_checked": 0,
                                                                   "exact_floor_below": 0})
        t["entries"] += 1
        if e.success:
            t["suf_mean"].append(e.suf_mean)
            t["suf_exact_mean"].append(e.suf_exact_mean)
            if "exact_floor_points_below" in e.checks:
                t["exact_floor_checked"] += 1
                t["exact_floor_below"] += int(e.checks["exact_floor_points_below"] > 0)
        else:
            t["failed"] += 1
            out["failed"] += 1
            out["failed_poses"].append({"task": e.task, "offset": list(e.offset), "status": e.status,
                                        "reason": e.reason})
    for t in out["tasks"].values():
        for key in ("suf_mean", "suf_exact_mean"):
            v = np.asarray([x for x in t.pop(key) if x is not None], float)
            t[key] = ({"min": float(v.min()), "median": float(np.median(v)), "max": float(v.max())}
                      if v.size else None)
    return out


def plot_library_map(lib, path, task: str | None = None):
    """The exact mean SUF of every successful entry at its start offset: an arrow from (x, y) along the start yaw,
    coloured by the SUF; failures as red crosses. Where to stand for the most robust plan."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    import numpy as np

    entries = lib.entries(task)
    groups = sorted({(e.task, e.objective) for e in entries})
    fig, axes = plt.subplots(1, max(1, len(groups)), figsize=(5.6 * max(1, len(groups)), 4.8), squeeze=False)
    try:
        for ax, (tk, obj) in zip(axes[0], groups):
            ok = [e for e in entries if (e.task, e.objective) == (tk, obj) and e.success]
            bad = [e for e in entries if (e.task, e.objective) == (tk, obj) and not e.success]
            span = max([1e-3] + [abs(v) for e in entries for v in e.offset[:2]])
            if ok:
                xy = np.array([e.offset[:2] for e in ok])
                yaw = np.radians([e.offset[2] for e in ok])
                suf = np.array([e.suf_exact_mean for e in ok])
                length = 0.45 * span
                q = ax.quiver(xy[:, 0], xy[:, 1], length * np.cos(yaw), length * np.sin(yaw), suf, cmap="viridis",
                              angles="xy", scale_units="xy", scale=1.0, width=0.005, headwidth=3.5,
                              headlength=4.0, zorder=3)
                ax.scatter(xy[:, 0], xy[:, 1], c="k", s=8, zorder=4)
                fig.colorbar(q, ax=ax, label="mean exact SUF [N]")
                best = ok[int(np.argmax(suf))]
                ax.set_title(f"{tk} ({obj}): {len(ok)} plans, {len(bad)} failed\nmost robust start: "
                             f"x {best.offset[0]:+.3f} m, y {best.offset[1]:+.3f} m, yaw {best.offset[2]:+.1f} deg "
                             f"({best.suf_exact_mean:.1f} N)", fontsize=9)
            else:
                ax.set_title(f"{tk} ({obj}): no plan, {len(bad)} failed", fontsize=9)
            if bad:
                xb = np.array([e.offset[:2] for e in bad])
                ax.scatter(xb[:, 0], xb[:, 1], marker="x", color="red", s=60, label="solve failed", zorder=5)
                ax.legend(fontsize=8)
            ax.set_xlim(-1.45 * span, 1.45 * span)
            ax.set_ylim(-1.45 * span, 1.45 * span)
            ax.set_xlabel("start offset x [m] (forward); arrows: start yaw")
            ax.set_ylabel("start offset y [m]")
            ax.set_aspect("equal")
            ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path


def _cmd_stats(args: argparse.Namespace) -> int:
    from roloma_planner.library.store import open_existing

    try:
        lib = open_existing(args.db)
    except ValueError as e:
        raise UsageError(f"{e} (build one with: roloma library build TASK --poses random:N)") from None
    db = lib.path
    with lib:
        out = library_stats(lib, args.task)
        if args.png:
            out["png"] = str(plot_library_map(lib, args.png, args.task))
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"[library] {db}: {out['entries']} entries, {out['failed']} failed")
    for name, t in out["tasks"].items():
        s, x = t["suf_mean"], t["suf_exact_mean"]
        print(f"  {name}: {t['entries']} entries, {t['failed']} failed" +
              (f"; mean SUF over poses {s['min']:.1f} / {s['median']:.1f} / {s['max']:.1f} N (min/median/max), "
               f"exact {x['min']:.1f} / {x['median']:.1f} / {x['max']:.1f} N" if s else "") +
              (f"; {t['exact_floor_checked'] - t['exact_floor_below']} of {t['exact_floor_checked']} never below "
               "their baseline's exact SUF" if t["exact_floor_checked"] else ""))
    for f in out["failed_poses"]:
        print(f"  failed at offset {f['offset']}: {f['status']} {f['reason'] or ''}".rstrip())
    if args.png:
        print(f"[library] wrote {out['png']}")
    return 0
