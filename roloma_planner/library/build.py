"""Building the library: one plan per robot start pose, planned by workers (a local process pool or a Ray cluster),
written by one writer (the calling process) as each result arrives.

A pose is the robot's start offset (x [m], y [m], yaw [deg]) from its nominal stance; the task's target stays
where the task puts it for the nominal stance (its `target_in_base` from the standing pose at the origin), so
the offsets sample the robot-to-prop poses an operator would stop at.

    from roloma_planner.library.build import build, poses_from_spec
    summary = build("turn_wheel", poses_from_spec("random:20", seed=1), db="lib.sqlite", workers=2)
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import socket
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from roloma_planner.library.settings import LibrarySettings, load_library_settings
from roloma_planner.library.store import Library
from roloma_planner.model.geometry import planar_yaw


@dataclass(frozen=True)
class Job:
    """One plan to make: task, objective, parameter overrides and the start offset (x [m], y [m], yaw [deg]);
    exact_floor_rounds: the robust plan's re-solves with exact cuts at most (`planner.plan`)."""

    task: str
    objective: str
    offset: tuple[float, float, float]
    params: dict = field(default_factory=dict, hash=False, compare=False)
    exact_floor_rounds: int = field(default=0, hash=False, compare=False)

    @property
    def key(self) -> str:
        x, y, yaw = self.offset
        return (f"{self.task}|{self.objective}|{json.dumps(self.params, sort_keys=True)}|"
                f"{x:.4f},{y:.4f},{yaw:.3f}")


def poses_from_spec(spec: str, seed: int = 0, settings: LibrarySettings | None = None
                    ) -> list[tuple[float, float, float]]:
    """Start offsets from a spec: `random:N` (uniform in config/library.yaml's ranges, `seed`), `grid:NX,NY,NYAW`
    (evenly over the ranges; 1 = the middle) or `list:x,y,yaw;x,y,yaw;...`. ValueError for a bad spec."""
    st = settings or load_library_settings()
    kind, _, arg = spec.partition(":")
    r = st.poses
    try:
        if kind == "random":
            n = int(arg)
            if n < 1:
                raise ValueError
            rng = np.random.default_rng(seed)
            pts = np.column_stack([rng.uniform(*r.x_m, n), rng.uniform(*r.y_m, n), rng.uniform(*r.yaw_deg, n)])
        elif kind == "grid":
            nx, ny, nyaw = (int(s) for s in arg.split(","))
            if min(nx, ny, nyaw) < 1:
                raise ValueError
            axes = [np.linspace(lo, hi, n) if n > 1 else np.array([(lo + hi) / 2])
                    for (lo, hi), n in ((r.x_m, nx), (r.y_m, ny), (r.yaw_deg, nyaw))]
            pts = np.array([(x, y, w) for x in axes[0] for y in axes[1] for w in axes[2]])
        elif kind == "list":
            pts = np.array([[float(v) for v in p.split(",")] for p in arg.split(";") if p.strip()])
            if pts.ndim != 2 or pts.shape[1] != 3 or not np.all(np.isfinite(pts)):
                raise ValueError
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f"--poses '{spec}': expected random:N, grid:NX,NY,NYAW or list:x,y,yaw;... "
                         "(N >= 1, finite numbers)") from None
    return [tuple(round(float(v), 6) for v in p) for p in pts]


def code_and_config_hash() -> tuple[str, str]:
    """Hashes (16 hex) of the planner core's sources and of the config files a plan depends on."""
    from roloma_planner.config import config_dir, repo_root

    root = repo_root() / "roloma_planner"
    code = hashlib.sha256()
    for f in sorted(root.rglob("*.py")):
        if not any(part in ("ros", "cli", "system") for part in f.relative_to(root).parts[:1]):
            code.update(f.relative_to(root).as_posix().encode())
            code.update(f.read_bytes())
    cfg = hashlib.sha256()
    for f in sorted(config_dir().rglob("*.yaml")):
        cfg.update(f.relative_to(config_dir()).as_posix().encode())
        cfg.update(f.read_bytes())
    return code.hexdigest()[:16], cfg.hexdigest()[:16]


def relative_pose(q_start: np.ndarray, target) -> tuple[float, float, float]:
    """The target (`requests.Pose`, world) in the start base's planar frame: (x [m], y [m], yaw [deg])."""
    import pinocchio as pin

    yaw0 = planar_yaw(pin.Quaternion(np.asarray(q_start[3:7], dtype=float)).toRotationMatrix())
    c, s = math.cos(yaw0), math.sin(yaw0)
    d = np.asarray(target.position, dtype=float)[:2] - np.asarray(q_start[:2], dtype=float)
    R = pin.Quaternion(np.asarray(target.quaternion, dtype=float)).toRotationMatrix()
    rel_yaw = math.degrees(math.remainder(planar_yaw(R) - yaw0, 2 * math.pi))
    return (c * d[0] + s * d[1], -s * d[0] + c * d[1], rel_yaw)


def task_target(task_name: str, params: dict, robot=None, q=None):
    """The task's default target (`requests.Pose`, world) for the robot standing at q (default: the nominal
    stance, at the origin)."""
    import pinocchio as pin

    from roloma_planner.model.robot import load_robot
    from roloma_planner.requests import Pose
    from roloma_planner.tasks import get_task

    robot = robot or load_robot()
    task = get_task(task_name)
    T = task.default_target(robot, robot.q_standing if q is None else q, task.resolve_params(params))
    return Pose(T.translation.copy(), pin.Quaternion(T.rotation).coeffs().copy())


def plan_job(job: Job, code_hash: str = "", config_hash: str = "") -> dict:
    """Plan one job and analyse it (Pinocchio checks, the paper's and the exact SUF); a row for `Library.add`.
    Runs in a worker: it must not raise for a failed solve or a request that cannot be posed."""
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.robustness import suf_profile
    from roloma_planner.nlp.verify import check_trajectory
    from roloma_planner.planner import plan, plan_exact_suf

    robot = load_robot()
    x, y, yaw = job.offset
    q0 = robot.standing(x, y, math.radians(yaw))
    row = {"key": job.key, "task": job.task, "objective": job.objective, "offset_x": x, "offset_y": y,
           "offset_yaw": yaw, "params_json": json.dumps(job.params, sort_keys=True), "success": 0,
           "code_hash": code_hash, "config_hash": config_hash, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        target = task_target(job.task, job.params, robot)
        row["rel_x"], row["rel_y"], row["rel_yaw"] = relative_pose(q0, target)
        t0 = time.perf_counter()
        res = plan(job.task, q_start=q0, target=target, params=job.params, objective=job.objective,
                   robot=robot, progress=None, exact_floor_rounds=job.exact_floor_rounds)   # robust only
        row.update(status=res.status, reason=res.reason or None, iterations=int(res.iterations),
                   solve_s=time.perf_counter() - t0)
        if res.success and res.trajectory is not None:
            traj = res.trajectory
            checks = check_trajectory(robot, traj)
            suf, exact = suf_profile(robot, traj), plan_exact_suf(robot, traj)
            floor = traj.meta["solver"].get("exact_floor") or {}
            if "points_below" in floor:     # the exact floor's outcome: mesh points below the baseline's exact SUF
                checks.update(exact_floor_rounds=floor["rounds"], exact_floor_points_below=floor["points_below"],
                              exact_floor_margin_n=floor["margin_after_n"])
            traj.meta["checks"] = checks
            traj.meta["library"] = {"key": job.key, "offset": list(job.offset),
                                    "relative": [row["rel_x"], row["rel_y"], row["rel_yaw"]]}
            row.update(success=1, suf_min=float(suf.suf.min()), suf_mean=float(suf.suf.mean()),
                       suf_exact_min=float(exact.min()), suf_exact_mean=float(exact.mean()),
                       checks_json=json.dumps({k: v for k, v in checks.items()
                                               if isinstance(v, (int, float, bool, str))}),
                       trajectory=traj.to_bytes())
    except ValueError as e:            # PlanningError (unreachable, bad parameter) and the like
        row.update(status="not posed", reason=str(e))
    return row


def _worker_init() -> None:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        os.nice(5)
    except OSError:
        pass


@dataclass
class BuildSummary:
    task: str
    total: int                  # poses asked for
    skipped: int                # already in the database (resumed)
    planned: int                # planned by this run
    failed: int                 # of those, solves that failed (stored as failed entries)
    wall_s: float
    workers: int
    engine: str                 # "process pool", "in process" or "ray <address>"
    interrupted: bool = False

    @property
    def plans_per_hour(self) -> float:
        return 3600.0 * self.planned / self.wall_s if self.wall_s > 0 and self.planned else 0.0

    def as_dict(self) -> dict:
        return {**self.__dict__, "plans_per_hour": self.plans_per_hour}


def build(task: str, poses: list[tuple[float, float, float]], *, db: str | Path | None = None,
          objective: str | None = None, params: dict | None = None, workers: int | None = None,
          ray_address: str | None = None, progress=None, exact_floor_rounds: int | None = None) -> BuildSummary:
    """Plan `task` at every start offset not yet in the database and store each result as it arrives (this
    process is the only writer). exact_floor_rounds (robust): re-solves with exact cuts per plan, at most (default
    config/library.yaml's); an entry's checks then hold the outcome (`exact_floor_points_below`, `..._margin_n`).
    ray_address: run the plans as Ray tasks ("local" starts a local instance with `workers` CPUs).
    progress(done, total, eta_s): after each stored result. KeyboardInterrupt stops submitting, keeps what was stored
    and returns with `interrupted`."""
    from roloma_planner.tasks import get_task

    st = load_library_settings()
    objective = objective or st.objective
    params = st.plan_params(params)
    workers = workers or st.workers
    rounds = st.exact_floor_rounds if exact_floor_rounds is None else int(exact_floor_rounds)
    if rounds < 0:
        raise ValueError(f"exact_floor_rounds must be >= 0, not {rounds}")
    get_task(task).resolve_params(params)            # a bad task or parameter fails here, before any work
    jobs = [Job(task, objective, p, params, rounds) for p in poses]
    lib = Library(db)
    have = lib.keys()
    todo = [j for j in jobs if j.key not in have]
    code_hash, config_hash = code_and_config_hash()
    t0 = time.perf_counter()
    done = failed = 0
    interrupted = False

    def store(row: dict) -> None:
        nonlocal done, failed
        lib.add(row)
        done += 1
        failed += 0 if row["success"] else 1
        if progress is not None:
            el = time.perf_counter() - t0
            progress(done, len(todo), el / done * (len(todo) - done))

    if ray_address:
        engine = f"ray {ray_address}"
        runner = _run_ray
    elif workers > 1:
        engine, runner = "process pool", _run_pool
    else:
        engine, runner = "in process", _run_inline
    try:
        runner(todo, workers, code_hash, config_hash, store, ray_address)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        lib.close()
    return BuildSummary(task, len(jobs), len(jobs) - len(todo), done, failed, time.perf_counter() - t0, workers,
                        engine, interrupted)


def _run_inline(todo, workers, code_hash, config_hash, store, _addr) -> None:
    for job in todo:
        store(plan_job(job, code_hash, config_hash))


def _run_pool(todo, workers, code_hash, config_hash, store, _addr) -> None:
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn"), initializer=_worker_init)
    try:
        pending = {pool.submit(plan_job, job, code_hash, config_hash) for job in todo}
        while pending:
            finished, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in finished:
                store(f.result())
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _run_ray(todo, workers, code_hash, config_hash, store, address: str) -> None:
    import ray

    started = not ray.is_initialized()
    if started:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, configure_logging=False)
        else:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
    try:
        remote = ray.remote(num_cpus=1)(_ray_plan_job)
        pending = [remote.remote(job, code_hash, config_hash) for job in todo]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            store(ray.get(finished[0]))
    finally:
        if started:
            ray.shutdown()


def _ray_plan_job(job: Job, code_hash: str, config_hash: str) -> dict:
    _worker_init()
    return plan_job(job, code_hash, config_hash)
