"""Conversions between ROS messages and roloma's types: the one home of message <-> type code.

`roloma_msgs` messages <-> `roloma_planner.requests` data classes, timed reference samples, whole-body
trajectories; and the standard messages the system publishes from them: `trajectory_msgs/JointTrajectory`,
the SUF spheres (`visualization_msgs/MarkerArray`), `tf2_msgs/TFMessage`. Stamps are sim time [s].
"""
from __future__ import annotations

import copy
import json
import struct
from typing import Callable

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose as PoseMsg
from roloma_msgs.msg import JointReference, SufProfile as SufProfileMsg
from roloma_msgs.srv import TaskRequest as TaskRequestSrv

from roloma_planner.requests import Pose, SufProfile, TaskRequest, TaskResult
from roloma_sim.control.reference import JointReferenceSample


def time_to_msg(t: float) -> Time:
    """Seconds -> builtin_interfaces/Time (t >= 0), to the nearest nanosecond. (Rounded as a whole: rounding
    the fraction alone took 1.9999999999 to (1 s, 0 ns), a stamp 1 s early once a second at 400 Hz.)"""
    sec, nanosec = divmod(int(round(t * 1e9)), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def time_from_msg(m: Time) -> float:
    return m.sec + m.nanosec * 1e-9


class WireTemplate:
    """A message whose layout never changes (the same strings, arrays of the same lengths), serialized once;
    `wire(stamp, **blocks)` patches its header stamp and float64 blocks into a copy of those bytes, ready for
    `Publisher.publish(bytes)`. The message rclpy would serialize (test_msgs checks it), at half the cost: a
    publish of the simulator's JointState (18 names, 3 arrays) took 24 µs through rclpy's conversion and 12 µs
    this way (no subscriber); in the running system the simulator's publishing fell from 0.44 to 0.39 of its loop.

    `blocks`: name -> (number of float64, a function writing that many values into a message). Each block is
    found in the serialized template by writing distinct values and searching for their bytes."""

    def __init__(self, msg, blocks: dict[str, tuple[int, Callable]]):
        from rclpy.serialization import serialize_message

        base = serialize_message(msg)
        if base[:2] != b"\x00\x01":
            raise ValueError("WireTemplate: expected little-endian CDR")

        def offset_of(what: str, put: Callable, pattern: bytes) -> int:
            """Where `pattern` lands in the serialized message once `put(probe)` wrote it (found exactly once)."""
            probe = copy.deepcopy(msg)
            put(probe)
            data = serialize_message(probe)
            i = data.find(pattern)
            if len(data) != len(base) or i < 0 or data.find(pattern, i + 1) >= 0:
                raise ValueError(f"WireTemplate: {what} not found once in the serialized message")
            return i

        self._bytes = bytearray(base)
        self._offsets: dict[str, tuple[int, int]] = {}
        for k, (name, (n, put)) in enumerate(blocks.items()):
            values = [1.0e5 + 1000.0 * k + i + 0.123456789 for i in range(n)]
            i = offset_of(f"block {name!r}", lambda m, put=put, values=values: put(m, values),
                          struct.pack(f"<{n}d", *values))
            self._offsets[name] = (i, n)
        sec, nanosec = 0x1234567, 0x7654321

        def put_stamp(m):
            m.header.stamp = Time(sec=sec, nanosec=nanosec)

        self._stamp_at = offset_of("the header stamp", put_stamp, struct.pack("<iI", sec, nanosec))

    def wire(self, stamp: Time, **blocks) -> bytes:
        """The serialized message with `stamp` and each block's values (sequences of floats)."""
        buf = self._bytes
        struct.pack_into("<iI", buf, self._stamp_at, stamp.sec, stamp.nanosec)
        for name, values in blocks.items():
            i, n = self._offsets[name]
            a = np.asarray(values, dtype="<f8")
            if a.shape != (n,):
                raise ValueError(f"WireTemplate: block {name!r} needs {n} values, got shape {a.shape}")
            buf[i:i + 8 * n] = a.tobytes()
        return bytes(buf)


def pose_to_msg(p: Pose) -> PoseMsg:
    m = PoseMsg()
    m.position.x, m.position.y, m.position.z = (float(x) for x in p.position)
    m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w = (float(x) for x in p.quaternion)
    return m


def pose_from_msg(m: PoseMsg) -> Pose:
    o = m.orientation
    return Pose([m.position.x, m.position.y, m.position.z], [o.x, o.y, o.z, o.w])


def task_request_to_msg(r: TaskRequest) -> TaskRequestSrv.Request:
    m = TaskRequestSrv.Request()
    m.task = r.task
    m.use_target_pose = r.target is not None
    if r.target is not None:
        m.target_pose = pose_to_msg(r.target)
    m.duration = float(r.duration)
    m.rate_hz = float(r.rate_hz)
    m.objective = r.objective
    m.execute = bool(r.execute)
    m.params_json = json.dumps(r.params) if r.params else ""
    return m


def task_request_from_msg(m: TaskRequestSrv.Request, task: str | None = None) -> TaskRequest:
    """`task` overrides the message's field (task-specific services). Bad JSON raises ValueError."""
    from roloma_planner.validation import LIMITS

    size = len(m.params_json.encode("utf-8", "replace"))
    if size > LIMITS["max_params_json_bytes"]:
        raise ValueError(f"params_json: {size} bytes (at most {LIMITS['max_params_json_bytes']})")
    for name, value in (("task", m.task), ("objective", m.objective)):
        if len(value) > LIMITS["max_name_chars"]:
            raise ValueError(f"{name}: {len(value)} characters (at most {LIMITS['max_name_chars']})")
    try:
        params = json.loads(m.params_json) if m.params_json.strip() else {}
    except json.JSONDecodeError as e:
        raise ValueError(f"params_json is not valid JSON: {e}") from None
    if not isinstance(params, dict):
        raise ValueError("params_json must be a JSON object")
    return TaskRequest(
        task=task if task is not None else m.task,
        target=pose_from_msg(m.target_pose) if m.use_target_pose else None,
        duration=m.duration, rate_hz=m.rate_hz, objective=m.objective or "baseline",
        execute=m.execute, params=params,
    )


def task_result_to_msg(r: TaskResult, m: TaskRequestSrv.Response | None = None) -> TaskRequestSrv.Response:
    m = m if m is not None else TaskRequestSrv.Response()
    m.success = bool(r.success)
    m.reason = r.reason
    m.trajectory_id = r.trajectory_id
    m.solve_time_s = float(r.solve_time_s)
    m.iterations = int(r.iterations)
    m.suf_min = float(r.suf_min)
    m.suf_mean = float(r.suf_mean)
    m.suf_exact_min = float(r.suf_exact_min)
    m.suf_exact_mean = float(r.suf_exact_mean)
    m.duration = float(r.duration)
    m.source = r.source
    return m


def task_result_from_msg(m: TaskRequestSrv.Response) -> TaskResult:
    return TaskResult(success=m.success, reason=m.reason, trajectory_id=m.trajectory_id,
                      solve_time_s=m.solve_time_s, iterations=m.iterations,
                      suf_min=m.suf_min, suf_mean=m.suf_mean, duration=m.duration,
                      suf_exact_min=m.suf_exact_min, suf_exact_mean=m.suf_exact_mean, source=m.source)


def suf_profile_to_msg(p: SufProfile, stamp: float = 0.0) -> SufProfileMsg:
    m = SufProfileMsg()
    m.header.stamp = time_to_msg(stamp)
    m.trajectory_id = p.trajectory_id
    m.frame = p.frame
    m.time = [float(x) for x in p.time]
    m.suf = [float(x) for x in p.suf]
    m.binding = list(p.binding)
    m.suf_min = p.suf_min
    m.suf_mean = p.suf_mean
    m.suf_exact = [float(x) for x in p.suf_exact]
    m.suf_exact_min = p.suf_exact_min
    m.suf_exact_mean = p.suf_exact_mean
    return m


def suf_profile_from_msg(m: SufProfileMsg) -> SufProfile:
    return SufProfile(time=np.array(m.time), suf=np.array(m.suf), frame=m.frame,
                      binding=list(m.binding), trajectory_id=m.trajectory_id, suf_exact=np.array(m.suf_exact))


def joint_reference_to_msg(s: JointReferenceSample, frame_id: str = "") -> JointReference:
    m = JointReference()
    m.header.stamp = time_to_msg(s.t)
    m.header.frame_id = frame_id
    m.name = list(s.names)
    m.position = [float(x) for x in s.position]
    m.velocity = [float(x) for x in s.velocity]
    m.effort = [float(x) for x in s.effort]
    m.index, m.count = int(s.index), int(s.count)
    m.trajectory_id = s.trajectory_id
    return m


def joint_reference_from_msg(m: JointReference) -> JointReferenceSample:
    return JointReferenceSample(t=time_from_msg(m.header.stamp), names=list(m.name),
                                position=np.array(m.position), velocity=np.array(m.velocity),
                                effort=np.array(m.effort), index=m.index, count=m.count,
                                trajectory_id=m.trajectory_id)


def trajectory_to_msg(traj, trajectory_id: str = "", stamp: float = 0.0):
    """roloma_planner.trajectory.Trajectory -> roloma_msgs/WholeBodyTrajectory (row-major arrays)."""
    from roloma_msgs.msg import WholeBodyTrajectory

    from roloma_planner.trajectory import json_default

    m = WholeBodyTrajectory()
    m.header.stamp = time_to_msg(stamp)
    m.header.frame_id = "world"
    m.trajectory_id = trajectory_id
    m.task = str(traj.meta.get("task", ""))
    m.t = traj.t.astype(float).tolist()
    m.q = traj.q.ravel().tolist()
    m.v = traj.v.ravel().tolist()
    m.tau = traj.tau.ravel().tolist()
    m.lam = traj.lam.ravel().tolist()
    m.stance = [bool(x) for x in traj.stance.ravel()]
    m.meta_json = json.dumps(traj.meta, default=json_default)
    return m


def trajectory_from_msg(m):
    """roloma_msgs/WholeBodyTrajectory (or the rosbags-decoded equivalent) -> Trajectory."""
    from roloma_planner.trajectory import Trajectory

    t = np.asarray(m.t, dtype=float)
    M, N = t.size, t.size - 1
    return Trajectory(t, np.asarray(m.q, float).reshape(M, 25), np.asarray(m.v, float).reshape(M, 24),
                      np.asarray(m.tau, float).reshape(N, 18), np.asarray(m.lam, float).reshape(N, 4, 3),
                      np.asarray(m.stance, bool).reshape(N, 4), json.loads(m.meta_json) if m.meta_json else {})


def joint_trajectory_to_msg(traj, joint_names, stamp):
    """trajectory_msgs/JointTrajectory of a Trajectory: joint positions [rad], velocities [rad/s] and the
    interval's torques [N m] per knot, times from start [s]; `stamp` a builtin_interfaces/Time."""
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    jt = JointTrajectory(joint_names=list(joint_names))
    jt.header.stamp = stamp
    for k, t in enumerate(traj.t):
        pt = JointTrajectoryPoint(positions=traj.q[k, 7:].tolist(), velocities=traj.v[k, 6:].tolist(),
                                  effort=traj.tau[min(k, traj.n_intervals - 1)].tolist())
        pt.time_from_start = time_to_msg(float(t))
        jt.points.append(pt)
    return jt


def suf_markers_to_msg(points, suf, every: int, frame_id: str = "world"):
    """visualization_msgs/MarkerArray: a sphere at every `every`-th point [m] (frame `frame_id`) with a
    diameter of SUF / 500 N m (100 N -> 0.2 m), red (0 N) to green (>= 100 N)."""
    from visualization_msgs.msg import Marker, MarkerArray

    ma = MarkerArray()
    for i, k in enumerate(range(0, len(points), every)):
        mk = Marker(ns="suf", id=i, type=Marker.SPHERE, action=Marker.ADD)
        mk.header.frame_id = frame_id
        mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = (float(x) for x in points[k])
        mk.pose.orientation.w = 1.0
        d = float(suf[k]) / 500.0            # sphere diameter [m]: 100 N -> 0.2 m
        mk.scale.x = mk.scale.y = mk.scale.z = max(d, 1e-3)
        mk.color.r, mk.color.g, mk.color.b, mk.color.a = 1.0 - min(suf[k] / 100, 1.0), min(suf[k] / 100, 1.0), 0.2, 0.5
        ma.markers.append(mk)
    return ma


def transforms_to_msg(transforms, stamp):
    """tf2_msgs/TFMessage of `roloma_planner.ros.tf_tree.Transform`s (parent, child, translation [m],
    quaternion (x, y, z, w)); `stamp` a builtin_interfaces/Time."""
    from geometry_msgs.msg import TransformStamped
    from tf2_msgs.msg import TFMessage

    msg = TFMessage()
    for tr in transforms:
        ts = TransformStamped()
        ts.header.stamp = stamp
        ts.header.frame_id, ts.child_frame_id = tr.parent, tr.child
        t, r = ts.transform.translation, ts.transform.rotation
        t.x, t.y, t.z = (float(x) for x in tr.translation)
        r.x, r.y, r.z, r.w = (float(x) for x in tr.quaternion)
        msg.transforms.append(ts)
    return msg


def reference_schedule_to_msgs(schedule, trajectory_id: str) -> list:
    """One roloma_msgs/JointReference per sample of a `ReferenceSchedule` (header stamps set when sent)."""
    n = schedule.count
    ref = schedule.ref
    return [JointReference(name=schedule.names, position=ref["q_joints"][i].tolist(),
                           velocity=ref["v_joints"][i].tolist(), effort=ref["tau"][i].tolist(), index=i,
                           count=n, trajectory_id=trajectory_id) for i in range(n)]
