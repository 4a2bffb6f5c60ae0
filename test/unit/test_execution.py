"""roloma_planner.execution: timed reference samples, grasp steps in robot time, the judged outcome."""
import math

import numpy as np
import pytest

from roloma_planner.execution import ExecutionSpec, judge
from roloma_sim.control.reference import GraspSteps, ReferenceSchedule
from roloma_planner.trajectory import Trajectory


def _traj(duration=1.0, rate=20.0, execution=None):
    n = int(round(duration * rate))
    t = np.arange(n + 1) / rate
    q = np.zeros((n + 1, 25))
    q[:, 6] = 1.0
    q[:, 7:] = np.linspace(0, 1, n + 1)[:, None]
    meta = {"joint_names": [f"j{i}" for i in range(18)], "task": "x", "execution": execution or {}}
    return Trajectory(t, q, np.zeros((n + 1, 24)), np.zeros((n, 18)), np.zeros((n, 4, 3)),
                      np.ones((n, 4), bool), meta)


def test_schedule_stamps_and_lookahead():
    s = ReferenceSchedule(_traj(), 400.0, "tid")
    s.start(10.0)
    assert s.count == 401 and s.stamp(0) == 10.0 and s.stamp(400) == pytest.approx(11.0)
    assert list(s.due(9.0)) == []                           # before the start: nothing is due
    assert (s.index_at(9.99), s.index_at(10.0), s.index_at(10.5), s.index_at(99.0)) == (-1, 0, 200, 400)
    first = s.due(10.0, lookahead=0.1)                      # 0.1 s ahead: 41 samples at once
    assert list(first) == list(range(41))
    assert list(s.due(10.0, lookahead=0.1)) == []           # each sample once
    assert list(s.due(10.0025, lookahead=0.1)) == [41]
    rest = list(s.due(12.0, lookahead=0.1))
    assert rest[0] == 42 and rest[-1] == 400 and s.done
    cut = ReferenceSchedule(_traj(), 400.0, "tid", t_start=0.0)
    assert list(cut.due(5.0, stop_at=0.5))[-1] == 200       # a stream cut short at 0.5 s
    smp = s.sample(200)
    assert smp.t == pytest.approx(10.5) and smp.index == 200 and smp.count == 401 and smp.trajectory_id == "tid"
    assert np.allclose(smp.position, 0.5)


def test_spec_travels_with_the_trajectory():
    spec = ExecutionSpec(prop="wheel", prop_joint="wheel_hinge", grasp=True, grasp_at_s=0.8,
                         expected_prop_motion_rad=-2 * math.pi)
    tr = _traj(execution=spec.to_meta())
    assert ReferenceSchedule(tr, 400.0).spec == spec
    assert ExecutionSpec.from_meta({}) == ExecutionSpec()            # a trajectory without: nothing to grasp


def test_grasp_steps_in_robot_time():
    spec = ExecutionSpec(prop="lever", prop_joint="lever_hinge", grasp=True, grasp_at_s=0.8, grasp_window_s=0.1)
    st = GraspSteps(spec, t_start=5.0, t_end=9.0, retry_s=0.02)
    assert st.poll(5.79) is None
    assert st.poll(5.80) == "grasp"
    assert st.poll(5.81) is None                    # waiting for the answer
    st.grasp_result(False)
    assert st.poll(5.81) is None and st.poll(5.82) == "grasp"      # asked again after retry_s
    st.grasp_result(True)
    assert st.grasped and st.poll(6.0) is None and not st.finished
    assert st.poll(9.0) == "release" and st.finished
    # never grasped: gives up after the window, nothing to release
    st2 = GraspSteps(spec, 0.0, 2.0)
    while True:
        a = st2.poll(st2._next_ask)
        if a != "grasp":
            break
        st2.grasp_result(False)
    assert st2.attempts >= 5 and not st2.grasped
    assert st2.poll(2.0) is None and st2.finished
    assert GraspSteps(ExecutionSpec(), 0.0, 1.0).finished           # no prop: nothing to do


def test_judge_says_what_the_robot_did():
    spec = ExecutionSpec(prop="wheel", prop_joint="wheel_hinge", grasp=True, expected_prop_motion_rad=-2 * math.pi,
                         min_prop_motion_ratio=330 / 360)
    good = {"outcome": "completed", "prop_motion_rad": {"wheel_hinge": math.radians(-355)}, "grasped": "wheel",
            "fell": False, "tracking_error_max_rad": 0.05}
    o = judge(spec, good)
    assert o["done"] and o["why_not"] == [] and o["prop_motion_achieved_deg"] == pytest.approx(-355)
    # what failed on the slow host: completed by the mode switcher, but 53 deg and no grasp
    bad = dict(good, prop_motion_rad={"wheel_hinge": math.radians(-53)}, grasped="")
    o = judge(spec, bad)
    assert not o["done"] and len(o["why_not"]) == 2
    assert any("no grasp" in w for w in o["why_not"]) and any("53.0 deg" in w for w in o["why_not"])
    assert not judge(spec, dict(good, fell=True))["done"]
    assert not judge(spec, dict(good, outcome="failed", reason="stream stopped"))["done"]
    assert not judge(spec, dict(good, prop_motion_rad={"wheel_hinge": math.radians(355)}))["done"]   # wrong way
    assert not judge(spec, dict(good, tracking_error_max_rad=0.9))["done"]
    assert judge(ExecutionSpec(), {"outcome": "completed", "fell": False})["done"]     # no prop task


def test_judge_a_lift_by_the_rise_while_held():
    spec = ExecutionSpec(prop="bucket", grasp=True, lift_body="bucket_bucket", expected_lift_m=0.3, min_lift_ratio=0.9)
    base = {"outcome": "completed", "grasped": "bucket", "fell": False, "tracking_error_max_rad": 0.1}
    assert judge(spec, {**base, "lift_m": {"bucket_bucket": 0.28}})["done"]
    low = judge(spec, {**base, "lift_m": {"bucket_bucket": 0.2}})
    assert not low["done"] and "rose 20.0 cm of the planned 30.0 cm" in low["why_not"][0]
    assert not judge(spec, {**base, "lift_m": {}})["done"]                      # never held: nothing measured
    assert ExecutionSpec.from_meta({"execution": spec.to_meta()}) == spec
