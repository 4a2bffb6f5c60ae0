"""The recorder writes a rosbag2/MCAP folder readable by rosbags and mcap, finalised on SIGINT, and a
recording cut by SIGKILL is recovered up to its last flushed chunk."""
import os
import signal
import time
from pathlib import Path

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
NODES = Path(__file__).parent / "nodes"


def _record(processes, out, seconds):
    talker = processes.start_python("talker", str(NODES / "talker.py"))
    assert processes.wait_for_line(talker, "talker ready", 30), talker.lines
    rec = processes.start_python("recorder", "roloma_planner.ros.nodes.recorder", str(out))
    assert processes.wait_for_line(rec, "recording /talker/reference", 30), rec.lines
    time.sleep(seconds)
    return talker, rec


def test_sigint_finalises_a_readable_bag(processes, tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from roloma_planner.ros.bag import read_messages, topic_types

    out = tmp_path / "bag"
    talker, rec = _record(processes, out, 2.0)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert rec.popen.wait(15) == 0, rec.lines
    assert (out / "metadata.yaml").is_file()
    types = topic_types(out)
    assert types["/talker/reference"] == "roloma_msgs/msg/JointReference"
    assert types["/talker/mode"] == "std_msgs/msg/String"
    msgs = list(read_messages(out))
    refs = [m for t, _, m in msgs if t == "/talker/reference"]
    assert len(refs) > 200                                  # ~2 s at 200 Hz
    idx = [m.index for m in refs]
    assert idx == sorted(idx) and idx[-1] - idx[0] + 1 - len(idx) <= 2   # no gaps
    assert [m.data for t, _, m in msgs if t == "/talker/mode"] == ["teleop"]    # latched, recorded once
    assert any(t == "/talker/suf" for t, _, _ in msgs)
    # the same file through the mcap library (what Foxglove uses), schemas from the file itself
    with open(next(out.glob("*.mcap")), "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        n = sum(1 for _, ch, _, _ in reader.iter_decoded_messages(topics=["/talker/reference"]))
        assert n == len(refs)
        assert reader.get_summary().statistics.message_count == len(msgs)


def test_sigkill_leaves_recoverable_chunks(processes, tmp_path):
    from roloma_planner.ros.bag import read_messages, recover

    out = tmp_path / "bag"
    talker, rec = _record(processes, out, 3.0)
    killed_at = time.time_ns()
    os.killpg(rec.popen.pid, signal.SIGKILL)
    rec.popen.wait(10)
    assert not (out / "metadata.yaml").exists()
    fixed = recover(out)
    refs = [(t, m) for topic, t, m in read_messages(fixed) if topic == "/talker/reference"]
    assert len(refs) > 200
    assert killed_at - refs[-1][0] < 2.0e9                 # at most ~1 s (one flush period) lost


def test_qos_in_the_metadata_and_latched_topics_replayed_as_latched(processes, tmp_path, rclpy_context):
    """Each topic's offered QoS goes into the bag's metadata (as rosbag2 writes it); `roloma replay`
    republishes a latched topic as latched: a subscriber that joins after its message was replayed still
    gets it (a volatile topic's past messages are not resent)."""
    import sys

    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from roloma_msgs.msg import JointReference
    from std_msgs.msg import String

    from roloma_planner.ros.bag import typestore

    out = tmp_path / "bag"
    talker, rec = _record(processes, out, 2.0)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert rec.popen.wait(15) == 0, rec.lines
    with AnyReader([out], default_typestore=typestore()) as reader:
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert [q.durability for q in qos["/talker/mode"]] == [QosDurability.TRANSIENT_LOCAL]
    assert [q.durability for q in qos["/talker/reference"]] == [QosDurability.VOLATILE]
    os.killpg(talker.popen.pid, signal.SIGINT)
    talker.popen.wait(15)

    node = __import__("rclpy").create_node("late_joiner", context=rclpy_context)
    ex = SingleThreadedExecutor(context=rclpy_context)
    ex.add_node(node)
    refs, modes = [], []
    node.create_subscription(JointReference, "/talker/reference", refs.append, 100)
    rep = processes.start("replay", [sys.executable, "-m", "roloma_planner.cli.main", "replay", str(out),
                                     "--topics", "/talker/mode", "/talker/reference"])
    deadline = time.monotonic() + 30
    while not refs and time.monotonic() < deadline:          # the replay has started (after the mode message)
        ex.spin_once(timeout_sec=0.05)
    t_join = time.monotonic() + 0.5
    while time.monotonic() < t_join:
        ex.spin_once(timeout_sec=0.05)
    node.create_subscription(String, "/talker/mode", modes.append,
                             QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
    deadline = time.monotonic() + 5
    while not modes and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    assert [m.data for m in modes] == ["teleop"], (modes, rep.lines)
    ex.shutdown()
    node.destroy_node()
