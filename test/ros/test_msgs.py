"""roloma_msgs round trip: data class -> message -> other process -> message -> data class."""
import json
import math
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(90)]

ECHO = str(Path(__file__).parent / "nodes" / "echo_server.py")


@pytest.fixture
def echo_node(processes, rclpy_context):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    server = processes.start_python("echo", ECHO)
    assert processes.wait_for_line(server, "echo ready", 30), "\n".join(server.lines)
    node = rclpy.create_node("roloma_msgs_test", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    yield node, ex
    ex.shutdown()
    node.destroy_node()
    assert server.alive(), "echo server died:\n" + "\n".join(server.lines)


def _call(node, ex, srv_type, name, request, timeout=20.0):
    client = node.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=timeout), f"service {name} not found"
    fut = client.call_async(request)
    ex.spin_until_future_complete(fut, timeout_sec=timeout)
    assert fut.done(), f"no response from {name}"
    return fut.result()


def _roundtrip_topic(node, ex, msg_type, name, msg, timeout=20.0):
    got = []
    node.create_subscription(msg_type, f"{name}_out", got.append, 10)
    pub = node.create_publisher(msg_type, f"{name}_in", 10)
    deadline = time.monotonic() + timeout
    while not got and time.monotonic() < deadline:
        pub.publish(msg)
        ex.spin_once(timeout_sec=0.1)
    assert got, f"nothing came back on {name}_out"
    return got[0]


def test_task_request_roundtrip(echo_node):
    from roloma_msgs.srv import TaskRequest as Srv
    from roloma_msgs_py.convert import task_request_from_msg, task_request_to_msg, task_result_from_msg
    from roloma_planner.requests import Pose, TaskRequest

    node, ex = echo_node
    req = TaskRequest("turn_wheel", Pose([1.5, -0.25, 0.75], [0.0, 0.0, 0.70710678, 0.70710678]),
                      duration=4.0, rate_hz=50.0, objective="robust", execute=True,
                      params={"radius": 0.2, "turns": 1})
    msg = task_request_to_msg(req)
    local = task_request_from_msg(msg)   # in-process inverse first
    assert (local.task, local.duration, local.rate_hz, local.objective, local.execute, local.params) == \
        (req.task, req.duration, req.rate_hz, req.objective, req.execute, req.params)
    np.testing.assert_array_equal(local.target.position, req.target.position)
    np.testing.assert_array_equal(local.target.quaternion, req.target.quaternion)
    res = task_result_from_msg(_call(node, ex, Srv, "echo_task", msg))
    echoed = json.loads(res.reason)
    assert echoed["task"] == "turn_wheel" and echoed["objective"] == "robust"
    assert echoed["use_target_pose"] is True
    np.testing.assert_allclose(echoed["pose"], [1.5, -0.25, 0.75, 0.0, 0.0, 0.70710678, 0.70710678])
    assert json.loads(echoed["params_json"]) == {"radius": 0.2, "turns": 1}
    assert res.success is True and res.trajectory_id == "turn_wheel-echo"
    assert res.solve_time_s == 4.0 and res.iterations == 50 and res.duration == 8.0
    assert res.suf_min == 1.5 and res.suf_mean == -0.25

    # no target pose (mocap), objective "none" -> NaN survives the trip
    req2 = TaskRequest("pull_lever", None, objective="none", execute=False)
    res2 = task_result_from_msg(_call(node, ex, Srv, "echo_task", task_request_to_msg(req2)))
    assert json.loads(res2.reason)["use_target_pose"] is False
    assert res2.success is False and math.isnan(res2.suf_mean)


def test_analyze_roundtrip(echo_node):
    from roloma_msgs.srv import AnalyzeTrajectory
    from roloma_msgs_py.convert import suf_profile_from_msg

    node, ex = echo_node
    req = AnalyzeTrajectory.Request(trajectory_path="/tmp/wheel.npz", frame="LF_KFE", legs=True)
    res = _call(node, ex, AnalyzeTrajectory, "echo_analyze", req)
    prof = suf_profile_from_msg(res.profile)
    assert res.success and res.reason == "/tmp/wheel.npz"
    assert prof.frame == "LF_KFE" and prof.trajectory_id == "/tmp/wheel.npz"
    np.testing.assert_allclose(prof.suf, [10.0, 20.0, 30.0])
    assert prof.binding[1] == "friction RH face 2"
    assert prof.suf_min == 10.0 and prof.suf_mean == 20.0


def test_suf_profile_and_reference_roundtrip(echo_node):
    from roloma_msgs.msg import JointReference, SolverProgress, SufProfile as SufMsg
    from roloma_msgs_py.convert import (joint_reference_from_msg, joint_reference_to_msg,
                                        suf_profile_from_msg, suf_profile_to_msg)
    from roloma_planner.model.robot import load_robot
    from roloma_planner.requests import SufProfile
    from roloma_sim.control.reference import JointReferenceSample

    node, ex = echo_node
    rng = np.random.default_rng(3)
    prof = SufProfile(time=np.linspace(0, 4, 201), suf=rng.uniform(40, 80, 201), frame="j2s6s200_end_effector",
                      binding=[f"torque j{i % 18}" for i in range(201)], trajectory_id="abc")
    back = suf_profile_from_msg(_roundtrip_topic(node, ex, SufMsg, "suf", suf_profile_to_msg(prof, 12.5)))
    np.testing.assert_array_equal(back.suf, prof.suf)
    np.testing.assert_array_equal(back.time, prof.time)
    assert back.binding == prof.binding and back.frame == prof.frame and back.trajectory_id == "abc"

    names = list(load_robot().joint_names)
    s = JointReferenceSample(t=3.0025, names=names, position=rng.normal(size=18),
                             velocity=rng.normal(size=18), effort=rng.normal(size=18),
                             index=1201, count=1601, trajectory_id="abc")
    back = joint_reference_from_msg(_roundtrip_topic(node, ex, JointReference, "ref", joint_reference_to_msg(s)))
    assert back.names == names and back.index == 1201 and back.count == 1601
    assert abs(back.t - 3.0025) < 1e-9
    for f in ("position", "velocity", "effort"):
        np.testing.assert_array_equal(getattr(back, f), getattr(s, f))

    prog = SolverProgress(task="turn_wheel", objective="robust", iteration=17, objective_value=-123.5,
                          constraint_violation=1e-7, dual_infeasibility=2e-3, elapsed_s=1.25, status="running")
    back = _roundtrip_topic(node, ex, SolverProgress, "progress", prog)
    assert (back.iteration, back.objective_value, back.status) == (17, -123.5, "running")


@pytest.mark.parametrize("t", [0.0, 1e-9, 0.5, 1.0, 1.9999999999, 2.0 - 1e-10, 7.9975, 123.0000000004, 86400.0])
def test_stamps_round_to_the_nearest_nanosecond(t):
    """builtin_interfaces/Time from seconds: nanosec always < 1e9, and the stamp within half a nanosecond of t
    (float rounding aside). The 400 Hz joint states once stamped (k - 1 s, 0) for the tick at k s."""
    from roloma_msgs_py.convert import time_from_msg, time_to_msg

    m = time_to_msg(t)
    assert 0 <= m.nanosec < 1_000_000_000
    assert time_from_msg(m) == pytest.approx(t, abs=1e-9)
    ticks = [time_from_msg(time_to_msg(k / 400.0)) for k in range(4000)]          # 10 s of control ticks
    assert all(b > a for a, b in zip(ticks, ticks[1:]))                          # in order, none a second early


def test_wire_template_is_what_rclpy_serializes():
    """The simulator's pre-serialized JointState and Odometry are rclpy's serialization of the same message (as long,
    and read back to an equal message: CDR's padding bytes are not defined, so bytes are not compared), for random
    values and stamps."""
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState

    from roloma_msgs_py.convert import WireTemplate, time_to_msg

    rng = np.random.default_rng(0)
    js = JointState(name=[f"joint_{i}" for i in range(18)], position=[0.0] * 18, velocity=[0.0] * 18,
                    effort=[0.0] * 18)
    wire = WireTemplate(js, {f: (18, lambda m, x, f=f: setattr(m, f, x)) for f in ("position", "velocity", "effort")})
    for _ in range(5):
        stamp = time_to_msg(float(rng.uniform(0, 1e5)))
        q, v, tau = rng.normal(size=(3, 18))
        ref = JointState(name=js.name, position=q.tolist(), velocity=v.tolist(), effort=tau.tolist())
        ref.header.stamp = stamp
        got = wire.wire(stamp, position=q, velocity=v, effort=tau)
        assert len(got) == len(serialize_message(ref)) and deserialize_message(got, JointState) == ref

    def put(m, x):
        p, o = m.pose.pose.position, m.pose.pose.orientation
        p.x, p.y, p.z, o.x, o.y, o.z, o.w = x

    od = Odometry(child_frame_id="base")
    od.header.frame_id = "world"
    wire = WireTemplate(od, {"pose": (7, put)})
    x = rng.normal(size=7)
    put(od, x.tolist())
    od.header.stamp = time_to_msg(12.5)
    got = wire.wire(time_to_msg(12.5), pose=x)
    assert len(got) == len(serialize_message(od)) and deserialize_message(got, Odometry) == od
    with pytest.raises(ValueError, match="needs 7 values"):
        wire.wire(time_to_msg(1.0), pose=x[:6])
