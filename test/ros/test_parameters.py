"""Node settings as ROS parameters: the YAML's values as defaults, overridden from a parameters file and
with -p, described (the YAML's comment, range, whether it changes at runtime), changed at runtime when the
node can apply it, refused with the reason otherwise (start-up only, out of range, wrong type)."""
import time

import pytest

from test.ros.launched import Params

pytestmark = [pytest.mark.ros, pytest.mark.timeout(180)]


def test_streamer_parameters_from_file_and_at_runtime(processes, rclpy_context, tmp_path):
    f = tmp_path / "streamer.yaml"
    f.write_text("roloma_streamer:\n  ros__parameters:\n    stream_lookahead_s: 0.3\n")
    proc = processes.start_python("streamer", "roloma_planner.ros.nodes.streamer", "--ros-args", "--params-file",
                                  str(f), "-p", "stream_start_delay_s:=0.2")
    assert processes.wait_for_line(proc, "streamer ready", 60), proc.lines
    p = Params(rclpy_context, "roloma_streamer")
    try:
        assert p.get("stream_lookahead_s", "stream_start_delay_s") == [0.3, 0.2]     # file, -p
        d = p.describe("stream_lookahead_s")
        assert "[s, sim]" in d.description and "range [0.02, 1.9]" in d.additional_constraints
        assert "runtime" in d.additional_constraints
        assert p.set("stream_lookahead_s", 0.4).successful and p.get("stream_lookahead_s") == [0.4]
        bad = p.set("stream_lookahead_s", 5.0)
        assert not bad.successful and "outside" in bad.reason, bad.reason
        bad = p.set("stream_lookahead_s", "soon")
        assert not bad.successful and "expected a number" in bad.reason, bad.reason
        assert p.get("stream_lookahead_s") == [0.4]                  # refused changes leave the value
    finally:
        p.close()


def test_simulator_applies_its_pace_and_refuses_start_up_settings(processes, rclpy_context):
    import json

    from std_msgs.msg import String

    proc = processes.start_python("sim", "roloma_planner.ros.nodes.simulator", "--ros-args", "-p", "realtime:=true",
                                  "-p", "task:=pull_lever")
    assert processes.wait_for_line(proc, "ready", 120), proc.lines
    p = Params(rclpy_context, "roloma_sim")
    status = []
    p.node.create_subscription(String, "/roloma/sim/status", lambda m: status.append(json.loads(m.data)), 10)
    try:
        assert p.get("task", "mocap_rate_hz") == ["pull_lever", 50.0]         # -p, and the YAML's default
        refused = p.set("task", "turn_wheel")
        assert not refused.successful and "start-up only" in refused.reason, refused.reason
        assert p.set("real_time_factor", 0.5).successful
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and not (status and status[-1].get("real_time_factor_target") == 0.5):
            p.ex.spin_once(timeout_sec=0.1)
        assert status and status[-1]["real_time_factor_target"] == 0.5, status[-1:]
    finally:
        p.close()


@pytest.mark.parametrize("module, args, message", [
    ("planner", ["-p", "config:=/nonexistent/system.yaml"], "roloma config not found: /nonexistent/system.yaml"),
    ("planner", ["-p", "solve_time_limit_s:=abc"], "planner.solve_time_limit_s: expected a number, got 'abc'"),
    ("streamer", ["-p", "stream_lookahead_s:=abc"], "planner.stream_lookahead_s: expected a number, got 'abc'"),
    ("simulator", ["-p", "realtime:=maybe"], "simulator.realtime: expected true or false, got 'maybe'"),
    ("host_monitor", ["-p", "config:=/nonexistent"], "roloma config not found: /nonexistent"),
    ("streamer", ["-p", "stream_lookahead_s:=[1"], "failed to initialize rcl: Couldn't parse parameter override"),
    ("recorder", ["-p", "x:=[1"], "Failed to parse ROS arguments: Couldn't parse parameter override"),
])
def test_bad_node_arguments_get_one_line_and_exit_2(module, args, message, tmp_path):
    """A node started with a bad parameter, value or config file (as `ros2 run` or a launch file would) says what is
    wrong in one line and exits with 2: no traceback, no half-started node."""
    import subprocess
    import sys

    extra = [str(tmp_path / "bag")] if module == "recorder" else []
    out = subprocess.run([sys.executable, "-m", f"roloma_planner.ros.nodes.{module}", *extra, "--ros-args", *args],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2, out.stderr[-2000:]
    assert "Traceback" not in out.stderr, out.stderr
    last = out.stderr.strip().splitlines()[-1]
    assert last.startswith(f"{module}.py: error: ") and message in last, last
