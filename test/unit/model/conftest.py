"""Fixtures of the model tests: the symbolic dynamics of the robot, built once (its Functions are cached)."""
import pytest

from roloma_planner.model.dynamics import SymbolicDynamics


@pytest.fixture(scope="session")
def sd(robot):
    return SymbolicDynamics(robot)
