"""The behaviour library (issue 19): builds locally and on Ray agree, an interrupted build resumes, a request at
a library pose is served at once and executes in the simulator, a request between poses is solved and checked.

Plans are NLP 1 (baseline) at 10 Hz to keep the suite short; the robust objective goes through the same code."""
import json
import math
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.library.build import build, task_target, poses_from_spec
from roloma_planner.library.lookup import serve
from roloma_planner.library.store import Library
from roloma_planner.requests import Pose

PARAMS = {"rate_hz": 10.0}
POSES = poses_from_spec("random:4", seed=3)


def _entries(db):
    with Library(db) as lib:
        return {e.key: (e, lib.trajectory(e.id) if e.success else None) for e in lib.entries()}


@pytest.fixture(scope="module")
def local_db(tmp_path_factory):
    db = tmp_path_factory.mktemp("library") / "local.sqlite"
    s = build("turn_wheel", POSES, db=db, objective="baseline", params=PARAMS, workers=2)
    assert (s.planned, s.skipped, s.failed, s.engine) == (4, 0, 0, "process pool")
    return db


def test_local_and_ray_builds_give_the_same_entries(local_db, tmp_path):
    db = tmp_path / "ray.sqlite"
    s = build("turn_wheel", POSES, db=db, objective="baseline", params=PARAMS, workers=2, ray_address="local")
    assert (s.planned, s.failed, s.engine) == (4, 0, "ray local")
    local, on_ray = _entries(local_db), _entries(db)
    assert sorted(local) == sorted(on_ray) and len(local) == 4
    for key, (e, traj) in local.items():
        r, rtraj = on_ray[key]
        assert e.success and r.success
        assert r.offset == e.offset and r.relative == pytest.approx(e.relative, abs=1e-12)
        assert r.suf_mean == pytest.approx(e.suf_mean, rel=1e-6)
        assert r.suf_exact_mean == pytest.approx(e.suf_exact_mean, rel=1e-6)
        np.testing.assert_allclose(rtraj.q, traj.q, atol=1e-6)
        np.testing.assert_allclose(rtraj.tau, traj.tau, atol=1e-4)
        assert e.code_hash == r.code_hash and e.config_hash == r.config_hash


def test_an_interrupted_build_resumes(tmp_path):
    """The build killed (SIGKILL, as a machine going down) after its first entries: the database is intact, every
    stored entry is whole, and the next run plans only what is missing."""
    db = tmp_path / "lib.sqlite"
    poses = "list:" + ";".join(",".join(f"{v:g}" for v in p) for p in poses_from_spec("random:6", seed=5))
    cmd = [sys.executable, "-m", "roloma_planner.cli.main", "library", "build", "turn_wheel", "--poses", poses,
           "--objective", "baseline", "--params", json.dumps(PARAMS), "--workers", "1", "--db", str(db), "--json"]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline = time.monotonic() + 240
    n = 0
    while time.monotonic() < deadline and p.poll() is None:
        if db.exists():
            with sqlite3.connect(db) as c:
                try:
                    n = c.execute("SELECT COUNT(*) FROM entries").fetchone()[0]
                except sqlite3.OperationalError:
                    n = 0
            if n >= 2:
                break
        time.sleep(0.05)
    os.killpg(p.pid, signal.SIGKILL)
    p.communicate(timeout=30)
    with sqlite3.connect(db) as c:
        assert c.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
    before = _entries(db)
    assert 2 <= len(before) < 6, len(before)
    assert all(e.success and traj.q.shape[0] == 41 for e, traj in before.values())     # whole entries
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert (summary["skipped"], summary["planned"], summary["total"]) == (len(before), 6 - len(before), 6)
    after = _entries(db)
    assert len(after) == 6 and set(before) <= set(after)


def _moved_request(robot, offset, world_shift=(1.5, -2.0), world_yaw_deg=40.0):
    """A start and target with the same relative pose as the entry at `offset`, elsewhere in the world (the whole
    scene moved by a yaw and a shift)."""
    x, y, yaw = offset
    Rw = pin.utils.rpyToMatrix(0.0, 0.0, math.radians(world_yaw_deg))
    p = Rw @ np.array([x, y, 0.0]) + np.array([*world_shift, 0.0])
    q0 = robot.standing(p[0], p[1], math.radians(yaw + world_yaw_deg))
    tgt = task_target("turn_wheel", PARAMS, robot)
    Rt = pin.Quaternion(tgt.quaternion).toRotationMatrix()
    pos = Rw @ tgt.position + np.array([*world_shift, 0.0])
    return q0, Pose(pos, pin.Quaternion(Rw @ Rt).coeffs())


def test_a_request_at_a_library_pose_is_served_and_executes(robot, local_db):
    from roloma_sim.execute import execute_trajectory

    with Library(local_db) as lib:
        entry = lib.entries()[0]
        q0, target = _moved_request(robot, entry.offset)
        served = serve(lib, "turn_wheel", q0, target, PARAMS, "baseline", robot=robot)
    assert served.source == "library" and served.entry.id == entry.id, served.why_not_served
    assert served.lookup_s < 0.5, served.lookup_s          # the bound: an answer at once
    traj = served.trajectory
    np.testing.assert_allclose(traj.q[0], q0, atol=1e-9)   # re-anchored to the robot's actual start
    assert served.checks["eom_rel"] < 1e-6 and served.checks["ee_pos_err"] < 1e-6
    np.testing.assert_allclose(traj.meta["task_params"]["target_position"], target.position, atol=1e-9)
    res = execute_trajectory(traj, robot=robot)
    out = res["outcome"]
    assert out["done"], out
    assert not res["fell"] and res["grasp"]["ok"], res["grasp"]
    assert res["prop"] == "wheel" and abs(res["prop_angle_change_deg"]) > 330.0     # the wheel turned


@pytest.mark.parametrize("warm_start", [False, True])
def test_a_request_between_poses_is_solved_and_checked(robot, local_db, warm_start):
    """Between two library poses: solved cold (the default, config/library.yaml) or warm-started from the nearest
    entry; either way from the robot's start, and it passes the checks."""
    import dataclasses

    from roloma_planner.library.settings import load_library_settings
    from roloma_planner.nlp.verify import check_trajectory

    settings = dataclasses.replace(load_library_settings().serve, warm_start=warm_start)
    a, b = POSES[0], POSES[1]
    mid = tuple((u + v) / 2 for u, v in zip(a, b))
    with Library(local_db) as lib:
        q0, target = _moved_request(robot, mid, world_shift=(0.0, 0.0), world_yaw_deg=0.0)
        served = serve(lib, "turn_wheel", q0, target, PARAMS, "baseline", robot=robot, settings=settings)
    assert served.source == ("warm start" if warm_start else "cold solve") and "away" in served.why_not_served
    assert served.result.success, served.result.reason
    chk = check_trajectory(robot, served.trajectory)
    assert chk["eom_rel"] < 1e-6 and chk["ee_pos_err"] < 1e-6 and chk["stance_drift"] < 1e-6
    np.testing.assert_allclose(served.trajectory.q[0], q0, atol=1e-6)


# a start whose first exact-robust NLP 3 (10 Hz) is below the baseline's exact SUF at 9 mesh points, and whose first
# re-solve IPOPT found infeasible while the cut at the fixed start asked more than the baseline there
FLOOR_POSE = (0.060255, -0.00419, -3.263154)


def test_a_robust_build_holds_the_exact_floor(robot, tmp_path):
    """Robust entries are built with the exact floor (`--exact-floor-rounds`, default config/library.yaml's): the
    stored plan's exact SUF, recomputed here, is nowhere below the baseline's (NLP 1 of the same start, solved here),
    the entry's checks say so, and `library stats` counts it."""
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.planner import plan

    db = tmp_path / "robust.sqlite"
    cli = [sys.executable, "-m", "roloma_planner.cli.main", "library"]
    out = subprocess.run(cli + ["build", "turn_wheel", "--poses", "list:" + ",".join(map(str, FLOOR_POSE)),
                                "--objective", "robust", "--params", json.dumps(PARAMS), "--workers", "1",
                                "--exact-floor-rounds", "6", "--db", str(db), "--json"],
                         capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.splitlines()[-1])["planned"] == 1
    ((e, traj),) = _entries(db).values()
    assert e.success, e.reason
    floor = traj.meta["solver"]["exact_floor"]
    assert floor["margin_before_n"] < -1.0 and floor["rounds"] >= 1      # the first solve was below: rounds were run
    assert e.checks["exact_floor_points_below"] == 0 and e.checks["exact_floor_rounds"] == floor["rounds"]
    q0 = robot.standing(FLOOR_POSE[0], FLOOR_POSE[1], math.radians(FLOOR_POSE[2]))
    base = plan("turn_wheel", q_start=q0, target=task_target("turn_wheel", PARAMS, robot), params=PARAMS,
                objective="baseline", robot=robot, progress=None)
    assert base.success
    s_base = exact_suf_profile(robot, base.trajectory).suf
    s_lib = exact_suf_profile(robot, traj).suf
    assert np.all(s_lib >= s_base - 1e-3), float((s_lib - s_base).min())
    st = subprocess.run(cli + ["stats", "--db", str(db)], capture_output=True, text=True, timeout=120)
    assert st.returncode == 0 and "1 of 1 never below their baseline's exact SUF" in st.stdout, st.stdout + st.stderr


def test_stats_json_and_map(local_db, tmp_path):
    png = tmp_path / "map.png"
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "library", "stats", "--db", str(local_db),
                          "--json", "--png", str(png)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    s = json.loads(out.stdout)
    assert (s["entries"], s["failed"]) == (4, 0)
    t = s["tasks"]["turn_wheel (baseline)"]
    assert t["entries"] == 4 and t["suf_mean"]["min"] <= t["suf_mean"]["median"] <= t["suf_mean"]["max"]
    assert png.stat().st_size > 10_000


def test_bad_library_commands_exit_2(tmp_path):
    for args in (["build", "turn_wheel", "--poses", "random:0", "--db", str(tmp_path / "x.sqlite")],
                 ["build", "nope", "--poses", "random:2", "--db", str(tmp_path / "x.sqlite")],
                 ["build", "turn_wheel", "--poses", "grid:2,x,1"],
                 ["build", "turn_wheel", "--poses", "random:2", "--exact-floor-rounds", "-1"],
                 ["stats", "--db", str(tmp_path / "missing.sqlite")]):
        out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "library", *args], capture_output=True,
                             text=True, timeout=120)
        assert out.returncode == 2 and "Traceback" not in out.stderr, (args, out.stderr)
        assert len(out.stderr.strip().splitlines()) == 1, out.stderr
