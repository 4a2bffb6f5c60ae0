"""The robot in Foxglove: /robot_description, /tf and /tf_static from the simulator node, read back from a
recording. Every URDF link resolves to `world`, and the composed chain equals Pinocchio's forward
kinematics at the recorded joint states and base pose. /diagnostics of the simulator and the recorder are
in the recording too."""
from __future__ import annotations

import os
import signal
import time

import numpy as np
import pinocchio as pin
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]


def test_tf_tree_resolves_from_a_recording(processes, tmp_path):
    from roloma_planner.model.robot import load_robot
    from roloma_planner.ros.bag import read_messages

    bag = tmp_path / "bag"
    rec = processes.start_python("recorder", "roloma_planner.ros.nodes.recorder", str(bag))
    assert processes.wait_for_line(rec, "recording to", 30)
    sim = processes.start_python("sim", "roloma_planner.ros.nodes.simulator", "--ros-args", "-p", "realtime:=true")
    assert processes.wait_for_line(sim, "roloma_sim ready", 60), sim.lines
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not all(any(f"recording {t} " in ln for ln in rec.lines)
                                                  for t in ("/tf", "/tf_static", "/robot_description")):
        time.sleep(0.1)
    time.sleep(3.0)                       # (the real-time factor needs 1 s of history, diagnostics come at 1 Hz)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert rec.popen.wait(20) == 0
    robot = load_robot()
    urdf = [m.data for _, _, m in read_messages(bag, ["/robot_description"])]
    assert urdf and urdf[0] == robot.urdf_path.read_text()
    static = {t.child_frame_id: t for _, _, m in read_messages(bag, ["/tf_static"]) for t in m.transforms}
    tfs = [m for _, _, m in read_messages(bag, ["/tf"])]
    assert len(tfs) > 20
    last = {t.child_frame_id: t for t in tfs[-1].transforms}
    tree = {**static, **last}
    links = [f.name for f in robot.model.frames if f.type == pin.FrameType.BODY]

    def to_world(name: str) -> pin.SE3:
        M, seen = pin.SE3.Identity(), set()
        while name != "world":
            assert name in tree and name not in seen, f"{name} does not resolve to world"
            seen.add(name)
            t = tree[name].transform
            X = pin.SE3(pin.Quaternion(t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z).toRotationMatrix(),
                        np.array([t.translation.x, t.translation.y, t.translation.z]))
            M, name = X * M, tree[name].header.frame_id
        return M

    # the recorded state at the stamp of that /tf message
    stamp = tfs[-1].transforms[0].header.stamp
    js = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, _, m in read_messages(bag, ["/joint_states"])}
    od = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, _, m in read_messages(bag, ["/roloma/odom"])}
    key = (stamp.sec, stamp.nanosec)
    assert key in js and key in od
    p, o = od[key].pose.pose.position, od[key].pose.pose.orientation
    idx = {n: i for i, n in enumerate(js[key].name)}
    q = np.concatenate([[p.x, p.y, p.z, o.x, o.y, o.z, o.w], [js[key].position[idx[n]] for n in robot.joint_names]])
    d = robot.model.createData()
    pin.framesForwardKinematics(robot.model, d, q)
    for name in links:
        M = to_world(name)
        assert np.allclose(M.homogeneous, d.oMf[robot.model.getFrameId(name)].homogeneous, atol=1e-6), name
    print(f"{len(links)} links resolve to world ({len(static)} static, {len(last)} on /tf)")
    diags = {st.name: {kv.key: kv.value for kv in st.values}
             for _, _, m in read_messages(bag, ["/diagnostics"]) for st in m.status}
    assert "roloma_sim: simulator" in diags and "roloma_recorder: recorder" in diags, sorted(diags)
    # the pace is reported (what it is depends on the host: 0.48x once here, in its first second beside the suite)
    assert float(diags["roloma_sim: simulator"]["real_time_factor"]) > 0.0
    assert float(diags["roloma_sim: simulator"]["real_time_factor_target"]) == 1.0
    assert diags["roloma_sim: simulator"]["late_samples"] == "0"
