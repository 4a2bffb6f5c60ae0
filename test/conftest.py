"""Shared test fixtures: an isolated ROS 2 domain, process groups that are always cleaned up, and the
robot and planned trajectories that several test files use (session-scoped: built once)."""
import os
from pathlib import Path

import pytest

from roloma_planner.system.processes import ProcessGroup, free_domain_id, isolated_ros_env

# The checkout under test: subprocesses run from here so that they import its packages.
REPO_ROOT = Path(__file__).resolve().parent.parent

# Every ROS participant of the test session (this process and its children) stays on the machine
# and on a private domain, whatever the environment CI or a developer runs us in.
# Under pytest-xdist each worker ("gw0", "gw1", ...) takes the next domain after one derived from the run's id, so the
# workers of one run never share a domain.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER", "")
DOMAIN_ID = (free_domain_id(int(os.environ["PYTEST_XDIST_TESTRUNUID"][:8], 16) + int(_WORKER[2:]))
             if _WORKER.startswith("gw") and os.environ.get("PYTEST_XDIST_TESTRUNUID") else free_domain_id())
os.environ.update({k: v for k, v in isolated_ros_env(DOMAIN_ID).items()
                   if k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE")})
os.environ.pop("ROS_LOCALHOST_ONLY", None)
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def ros_domain() -> int:
    return DOMAIN_ID


@pytest.fixture
def processes():
    """A ProcessGroup on the test domain; every process it started is stopped at teardown."""
    group = ProcessGroup(isolated_ros_env(DOMAIN_ID))
    try:
        yield group
    finally:
        group.stop(timeout=5.0)


@pytest.fixture
def rclpy_context():
    """An initialised rclpy Context on the test domain (shut down at teardown)."""
    import rclpy

    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=DOMAIN_ID)
    try:
        yield ctx
    finally:
        ctx.try_shutdown()


# ---- the robot and the planned trajectories several tests use: built once per session ------------------
# Each plan fixture is solved with exactly the arguments its tests were written for (task, rate, objective)
# and its name says which; a test that needs another plan adds a fixture here rather than solving in its module.

@pytest.fixture(scope="session")
def robot():
    """`load_robot()`: the robot description (cached by the loader too; treat as read-only)."""
    from roloma_planner.model.robot import load_robot

    return load_robot()


def _plan(task: str, **kwargs):
    from roloma_planner.planner import plan

    res = plan(task, progress=None, **kwargs)
    assert res.success, res.reason
    return res.trajectory


@pytest.fixture(scope="session")
def wheel_25hz():
    """turn_wheel, NLP 1 (baseline objective) at 25 Hz from standing: 100 intervals over 4 s."""
    return _plan("turn_wheel", params={"rate_hz": 25.0})


@pytest.fixture(scope="session")
def lever_25hz():
    """pull_lever, NLP 1 (baseline objective) at 25 Hz from standing."""
    return _plan("pull_lever", params={"rate_hz": 25.0})


@pytest.fixture(scope="session")
def wheel_10hz():
    """turn_wheel, NLP 1 (baseline objective) at 10 Hz from standing."""
    return _plan("turn_wheel", params={"rate_hz": 10})


@pytest.fixture(scope="session")
def footstep_20hz(robot):
    """The footstep experiment (reach_point, `experiments.footstep_optimisation`) at 20 Hz: runs nominal
    (footholds given), baseline (footholds optimised, NLP 1) and proposed (footholds optimised, paper's NLP 3)."""
    from roloma_planner.cli import experiments as ex

    e = ex.footstep_optimisation(rate_hz=20.0, robot=robot)
    assert e.success, {k: r.status for k, r in e.runs.items()}
    return e


def _planner_key() -> str:
    """Hash of everything a default turn_wheel plan depends on (planner sources and configs)."""
    import hashlib

    from roloma_planner.config import config_dir, repo_root

    h = hashlib.sha256()
    files = sorted((repo_root() / "roloma_planner").rglob("*.py"))
    files += [config_dir() / f for f in ("robot.yaml", "solver.yaml", "tasks/turn_wheel.yaml")]
    for f in files:
        if f.is_file():
            h.update(str(f.name).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


@pytest.fixture(scope="session")
def wheel_default_rate():
    """turn_wheel planned with `plan("turn_wheel")` (the task's default rate; ~8 s on an idle machine),
    cached under the roloma cache, keyed by a hash of the planner's sources and configs."""
    from roloma_planner.config import cache_dir
    from roloma_planner.trajectory import Trajectory

    path = cache_dir() / "test_sim" / f"turn_wheel-{_planner_key()}.npz"
    if path.is_file():
        try:
            return Trajectory.load(path)
        except ValueError:
            path.unlink()
    _plan("turn_wheel").save(path)
    return Trajectory.load(path)
