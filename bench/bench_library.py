"""Library build throughput: plans per hour with 1 worker (in process), 2 workers (process pool) and a local Ray
instance (2 CPUs), the same poses each time into fresh databases, beside a calibration workload of the same run;
and the single writer's cost per entry, for the throughput model of a large cluster.

Usage: python -m bench.bench_library [--json] [--task turn_wheel] [--poses random:6] [--objective robust]
                                     [--rate-hz 25] [--no-ray]
       roloma bench library [--json] [-- --poses random:8 ...]

Warm start (`--between N`, default 3): requests at the midpoints between library poses, solved warm-started from
the nearest entry (`lookup.serve`) and cold (`planner.plan`), iterations and wall time side by side.
Calibration: one NLP 1 solve of turn_wheel at 25 Hz in this process (min of 3), so figures from different days
(machine speed varies 2-4x here) can be compared as plans per calibration unit.
Model: a cluster of n nodes with c cores plans n*c / t_plan entries per second while the one writer stores
1 / t_write: the writer stops scaling at n*c = t_plan / t_write cores.
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, UsageError, positive_float


def _calibration() -> float:
    from roloma_planner.planner import plan

    best = float("inf")
    for _ in range(3):
        t0 = time.perf_counter()
        res = plan("turn_wheel", params={"rate_hz": 25.0}, progress=None)
        assert res.success, res.reason
        best = min(best, time.perf_counter() - t0)
    return best


def _writer_cost(db: Path) -> dict:
    """Time to store one entry (copying the first entry's row back in under new keys) and its blob size."""
    from roloma_planner.library.store import COLUMNS, Library

    with Library(db) as lib:
        cols = ", ".join(COLUMNS)
        row = dict(zip(COLUMNS, lib.db.execute(f"SELECT {cols} FROM entries LIMIT 1").fetchone()))
        n = 50
        t0 = time.perf_counter()
        for i in range(n):
            lib.add({**row, "key": f"{row['key']}#bench{i}"})
        dt = (time.perf_counter() - t0) / n
        lib.db.execute("DELETE FROM entries WHERE key LIKE '%#bench%'")
        lib.db.commit()
    return {"write_s": dt, "blob_bytes": len(row["trajectory"] or b"")}


def _warm_vs_cold(db: Path, args, poses) -> list[dict]:
    import math

    from roloma_planner.library.build import task_target
    from roloma_planner.library.lookup import serve
    from roloma_planner.library.store import Library
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.robustness import suf_profile
    from roloma_planner.planner import plan

    robot = load_robot()
    params = {"rate_hz": args.rate_hz}
    target = task_target(args.task, params, robot)
    out = []
    for i in range(min(args.between, len(poses) - 1)):
        mid = tuple((a + b) / 2 for a, b in zip(poses[i], poses[i + 1]))
        q0 = robot.standing(mid[0], mid[1], math.radians(mid[2]))
        t0 = time.perf_counter()
        with Library(db) as lib:
            served = serve(lib, args.task, q0, target, params, args.objective, robot=robot)
        warm_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        cold = plan(args.task, q_start=q0, target=target, params=params, objective=args.objective, robot=robot,
                    progress=None)
        cold_s = time.perf_counter() - t0
        w = served.result
        out.append({"offset": [round(v, 3) for v in mid], "source": served.source,
                    "warm_ok": bool(w is not None and w.success), "warm_iterations": w.iterations if w else 0,
                    "warm_s": warm_s, "cold_ok": cold.success, "cold_iterations": cold.iterations, "cold_s": cold_s,
                    "warm_suf_mean": float(suf_profile(robot, w.trajectory).suf.mean()) if w and w.success else 0.0,
                    "cold_suf_mean": float(suf_profile(robot, cold.trajectory).suf.mean()) if cold.success else 0.0})
    return out


def main(argv=None) -> int:
    ap = ArgumentParser(prog="roloma bench library")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--task", default="turn_wheel")
    ap.add_argument("--poses", default="random:6")
    ap.add_argument("--objective", default="robust", choices=["robust", "baseline"])
    ap.add_argument("--rate-hz", type=positive_float, default=25.0)
    ap.add_argument("--no-ray", action="store_true", help="skip the Ray run")
    ap.add_argument("--between", type=int, default=3, help="warm-vs-cold requests between library poses")
    args = ap.parse_args(argv)

    from roloma_planner.library.build import build, poses_from_spec

    try:
        poses = poses_from_spec(args.poses, seed=11)
    except ValueError as e:
        raise UsageError(str(e)) from None
    calib = _calibration()
    runs = [("in process", 1, None), ("process pool", 2, None)] + ([] if args.no_ray else [("ray local", 2, "local")])
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, workers, ray in runs:
            db = Path(tmp) / f"{name.replace(' ', '_')}.sqlite"
            s = build(args.task, poses, db=db, objective=args.objective, params={"rate_hz": args.rate_hz},
                      workers=workers, ray_address=ray)
            rows.append({"engine": name, "workers": workers, "plans": s.planned, "failed": s.failed,
                         "wall_s": s.wall_s, "plans_per_hour": s.plans_per_hour,
                         "plans_per_calibration": s.planned * calib / s.wall_s if s.wall_s else 0.0})
            writer = _writer_cost(db) if s.planned else {"write_s": float("nan"), "blob_bytes": 0}
            if name == "in process":
                warm = _warm_vs_cold(db, args, poses)
    t_plan = rows[0]["wall_s"] / max(rows[0]["plans"], 1)            # one core, in process
    cores_at_writer_limit = t_plan / writer["write_s"]
    model = {"t_plan_s": t_plan, "t_write_s": writer["write_s"], "blob_bytes": writer["blob_bytes"],
             "cores_at_writer_limit": cores_at_writer_limit,
             "cluster_100x8_plans_per_hour": 3600 * min(800 / t_plan, 1 / writer["write_s"])}
    if args.json:
        for w in warm:
            emit({"bench": "library_warm_start", **w})
        for r in rows:
            emit({"bench": "library", "task": args.task, "objective": args.objective, "rate_hz": args.rate_hz,
                  "nlp1_calibration_s": calib, **r})
        emit({"bench": "library_model", **model})
        return 0
    print(f"library build: {args.task} ({args.objective}, {args.rate_hz:g} Hz), {len(poses)} poses; calibration "
          f"(one NLP 1, turn_wheel 25 Hz) {calib:.2f} s")
    print(f"{'engine':<14} {'workers':>7} {'plans':>6} {'failed':>6} {'wall [s]':>9} {'plans/h':>8} {'per calib.':>10}")
    for r in rows:
        print(f"{r['engine']:<14} {r['workers']:>7} {r['plans']:>6} {r['failed']:>6} {r['wall_s']:>9.1f} "
              f"{r['plans_per_hour']:>8.0f} {r['plans_per_calibration']:>10.3f}")
    for w in warm:
        print(f"between poses {w['offset']}: warm start {w['warm_iterations']} it / {w['warm_s']:.1f} s "
              f"({'ok' if w['warm_ok'] else 'failed'}), cold {w['cold_iterations']} it / {w['cold_s']:.1f} s "
              f"({'ok' if w['cold_ok'] else 'failed'}); mean SUF warm {w['warm_suf_mean']:.1f} N, cold "
              f"{w['cold_suf_mean']:.1f} N")
    print(f"writer: {model['t_write_s'] * 1e3:.2f} ms per entry ({model['blob_bytes'] / 1e3:.0f} kB blob); one plan "
          f"{t_plan:.1f} s per core: the single writer keeps up with {cores_at_writer_limit:.0f} cores; "
          f"100 nodes x 8 cores: {model['cluster_100x8_plans_per_hour']:.0f} plans per hour")
    return 0


if __name__ == "__main__":
    sys.exit(main())
