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
