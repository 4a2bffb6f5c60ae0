"""Shared test fixtures: an isolated ROS 2 domain and process groups that are always cleaned up."""
import os
from pathlib import Path

import pytest

from roloma_planner.system.processes import ProcessGroup, free_domain_id, isolated_ros_env

# The checkout under test: subprocesses run from here so that they import its packages.
REPO_ROOT = Path(__file__).resolve().parent.parent

# Every ROS participant of the test session (this process and its children) stays on the machine
# and on a private domain, whatever the environment CI or a developer runs us in.
DOMAIN_ID = free_domain_id()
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
