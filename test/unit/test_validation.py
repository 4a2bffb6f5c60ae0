"""roloma_planner.validation: typed task parameters from the YAML defaults, solver options, sizes, files;
and the stop request that the planner's memory guard uses."""
import json
import re
import math

import numpy as np
import pytest

from roloma_planner.planner import plan
from roloma_planner.tasks import get_task
from roloma_planner.trajectory import Trajectory
from roloma_planner.validation import (LIMITS, ValidationError, check_params, check_problem_size,
                                       check_solver_options, load_trajectory_checked)


def test_params_typed_by_their_defaults():
    d = {"radius": 0.15, "revolutions": 1.0, "cycles": 1, "gait": ["RH", "RF"], "axis": None, "name": "RH",
         "target_in_base": {"position": [0.9, 0.0, 0.7], "rpy_deg": [90.0, 0.0, -90.0]}}
    out = check_params(d, {"radius": 1, "target_in_base": {"position": [1, 0, 0.5]}})
    assert out["radius"] == 1.0 and out["target_in_base"]["rpy_deg"] == [90.0, 0.0, -90.0]   # nested default kept
    cases = [
        ("radius", None, "params_json.radius: null"),
        ("radius", "x", "params_json.radius: expected a number"),
        ("radius", math.nan, "params_json.radius: nan is not a finite number"),
        ("radius", math.inf, "not a finite number"),
        ("radius", True, "expected a number"),
        ("cycles", 1.5, "params_json.cycles: expected a whole number"),
        ("gait", "RH", "params_json.gait: expected a list"),
        ("gait", [1], "params_json.gait[0]: expected a string"),
        ("axis", [1, 2], "params_json.axis: expected null, a number or a list of 3 numbers"),
        ("name", "x" * 1000, "params_json.name: string of 1000 characters"),
        ("target_in_base", "here", "params_json.target_in_base: expected an object"),
        ("target_in_base", {"position": [1, 2]}, "params_json.target_in_base.position: expected 3 numbers"),
        ("target_in_base", {"position": [1, 2, math.inf]}, "params_json.target_in_base.position[2]"),
        ("target_in_base", {"where": 1}, "unknown key(s) ['where']"),
    ]
    for key, value, msg in cases:
        with pytest.raises(ValidationError, match=re.escape(msg)):
            check_params(d, {key: value})
    with pytest.raises(ValidationError, match="unknown parameter"):
        check_params(d, {"colour": "red"})
    assert check_params(d, {"axis": None})["axis"] is None and check_params(d, {"axis": 3})["axis"] == 3
    assert check_params(d, {"target_in_base": None}, nullable=("target_in_base",))["target_in_base"] is None


def test_every_task_refuses_null_nan_and_sizes():
    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    for task in ("turn_wheel", "pull_lever"):
        t = get_task(task)
        for params, field in (({"pos_tol": None}, "pos_tol"), ({"reach_time": math.nan}, "reach_time"),
                              ({"duration": 1e6}, "duration"), ({"duration": 30.0, "rate_hz": 100.0}, "intervals"),
                              ({"pos_tol": -0.1}, "pos_tol")):
            with pytest.raises(ValueError, match=field):
                t.problem(robot, robot.q_standing, params=params)
    with pytest.raises(ValidationError, match="final_angle_deg: null"):
        get_task("pull_lever").problem(robot, robot.q_standing, params={"final_angle_deg": None})


def test_solver_options_allow_list_and_sizes():
    assert check_solver_options({"max_iter": 100, "tol": 1e-6, "mu_strategy": "adaptive"}) == \
        {"max_iter": 100, "tol": 1e-6, "mu_strategy": "adaptive"}
    for opts, msg in (({"max_iter": -1}, "max_iter: -1 outside"), ({"max_iter": "abc"}, "expected a finite number"),
                      ({"tol": -1}, "tol: -1 outside"), ({"linear_solver": "ma57"}, "not an allowed solver option"),
                      ({"mu_strategy": "fast"}, "is not one of"), ("x", "expected an object")):
        with pytest.raises(ValidationError, match=msg):
            check_solver_options(opts)
    check_problem_size(4.0, 50.0)
    with pytest.raises(ValidationError, match="intervals"):
        check_problem_size(LIMITS["max_duration_s"], 100.0)


def test_trajectory_files(tmp_path):
    n = 4
    q = np.zeros((n + 1, 25))
    q[:, 6] = 1
    good = dict(t=np.arange(n + 1) * 0.1, q=q, v=np.zeros((n + 1, 24)), tau=np.zeros((n, 18)),
                lam=np.zeros((n, 4, 3)), stance=np.ones((n, 4), bool))
    Trajectory(**good, meta={"task": "x"}).save(tmp_path / "ok.npz")
    assert load_trajectory_checked(tmp_path / "ok.npz").meta == {"task": "x"}
    np.savez(tmp_path / "meta_list.npz", **good, meta=np.array(json.dumps([1])))
    (tmp_path / "empty.npz").write_bytes(b"")
    (tmp_path / "trunc.npz").write_bytes((tmp_path / "ok.npz").read_bytes()[:100])
    t0 = good["t"].copy()
    t0[2] = t0[1]
    np.savez(tmp_path / "zero_dt.npz", **{**good, "t": t0})
    for name, msg in (("meta_list", "meta must be a JSON object"), ("empty", "is empty"), ("trunc", "not a readable"),
                      ("zero_dt", "increase strictly"), ("missing", "is not a file")):
        with pytest.raises(ValidationError, match=msg):
            load_trajectory_checked(tmp_path / f"{name}.npz")


def test_a_progress_sink_can_stop_the_solve():
    """The planner's memory guard returns True from the progress sink: IPOPT stops, the plan fails."""
    calls = []

    def sink(it, f, viol, elapsed):
        calls.append(it)
        return it >= 2

    res = plan("reach_point", progress=sink, params={"rate_hz": 10.0})
    assert not res.success and "User_Requested_Stop" in res.status and max(calls) == 2
