"""The launched system for the ROS tests: `roloma launch --headless --record BAG` on the test's private
domain, every process stopped at the end."""
import contextlib
import os
import signal
import sys
import time


def spin_until(ex, cond, timeout: float) -> bool:
    """Spin the executor `ex` until `cond()` or `timeout` [s, wall]; returns cond()."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.02)
        if cond():
            return True
    return cond()


@contextlib.contextmanager
def launched_system(bag, *args: str, ready_s: float = 180.0):
    """Yields the launcher's ManagedProcess once it says "system ready" (extra `args` for `roloma launch`)."""
    from roloma_planner.system.processes import ProcessGroup, isolated_ros_env
    from test.conftest import DOMAIN_ID

    group = ProcessGroup(isolated_ros_env(DOMAIN_ID))
    try:
        launcher = group.start("launch", [sys.executable, "-m", "roloma_planner.cli.main", "launch", "--headless",
                                          "--record", str(bag), *args])
        assert group.wait_for_line(launcher, "system ready", ready_s), "\n".join(launcher.lines[-40:])
        yield launcher
    finally:
        group.stop(timeout=10.0)


def system_config_for(task: str | None, directory, **simulator) -> str:
    """A copy of config/system.yaml (`--config` of `roloma launch`) whose simulator puts `task`'s prop in front of the
    robot (None: the default layout), with simulator settings `simulator` (e.g. start_x=1.5); its path."""
    from pathlib import Path

    from roloma_planner.config import config_dir

    text = (config_dir() / "system.yaml").read_text()
    edits = ({"task": task} if task else {}) | simulator
    section = text.index("\nsimulator:")
    for key, value in edits.items():
        j = text.index(f"\n  {key}: ", section) + len(key) + 5          # the value's first character
        end = min(text.index(" ", j), text.index("\n", j))
        text = text[:j] + str(value) + text[end:]
    cfg = Path(directory) / f"{task or 'layout'}_system.yaml"
    cfg.write_text(text)
    return str(cfg)


def task_over_ros(tmp_path, task: str, config: str, rate_hz: float = 20.0):
    """`roloma launch --headless --record` with `config`, the operator calls /roloma/<task> and waits for what the
    robot did, then Ctrl-C. Returns (the call's answer, the outcome recorded for its trajectory on
    /roloma/task_outcome, the recording's folder); asserts the launcher stopped cleanly and the task was done."""
    import json

    from roloma_planner.ros.bag import read_messages
    from roloma_planner.ros.client import call_task
    from test.conftest import DOMAIN_ID

    bag = tmp_path / "bag"
    with launched_system(bag, "--config", config) as launcher:
        res = call_task(task, rate_hz=rate_hz, wait=True, timeout=600, domain=DOMAIN_ID)
        assert stop(launcher) == 0, launcher.lines[-20:]
    assert res["success"], res
    print(f"[{task} over ROS] {res['outcome']}")
    assert res["executed"] and res["outcome"]["done"], res["outcome"]
    recorded = [json.loads(m.data) for _, _, m in read_messages(bag, ["/roloma/task_outcome"])]
    mine = [r for r in recorded if r["trajectory_id"] == res["trajectory_id"]]
    assert mine, recorded
    return res, mine[-1], bag


def stop(launcher) -> int:
    """Ctrl-C to the launcher (the recording is finalised); its exit code."""
    os.killpg(launcher.popen.pid, signal.SIGINT)
    return launcher.popen.wait(60)


class Params:
    """get / set / describe through a node's standard parameter services."""

    def __init__(self, ctx, node_name: str):
        import rclpy
        from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
        from rclpy.executors import SingleThreadedExecutor

        self.node = rclpy.create_node("param_probe", context=ctx)
        self.ex = SingleThreadedExecutor(context=ctx)
        self.ex.add_node(self.node)
        self.cli = {k: self.node.create_client(t, f"/{node_name}/{k}") for k, t in
                    (("get_parameters", GetParameters), ("set_parameters", SetParameters),
                     ("describe_parameters", DescribeParameters))}
        for c in self.cli.values():
            assert c.wait_for_service(timeout_sec=30.0), c.srv_name

    def _call(self, name, req):
        fut = self.cli[name].call_async(req)
        deadline = time.monotonic() + 10
        while not fut.done() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.05)
        return fut.result()

    def get(self, *names):
        from rcl_interfaces.srv import GetParameters
        from rclpy.parameter import parameter_value_to_python

        res = self._call("get_parameters", GetParameters.Request(names=list(names)))
        return [parameter_value_to_python(v) for v in res.values]

    def set(self, name, value):
        from rcl_interfaces.srv import SetParameters
        from rclpy.parameter import Parameter

        res = self._call("set_parameters", SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()]))
        return res.results[0]

    def describe(self, name):
        from rcl_interfaces.srv import DescribeParameters

        return self._call("describe_parameters", DescribeParameters.Request(names=[name])).descriptors[0]

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
