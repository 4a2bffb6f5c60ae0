"""The launched system for the ROS tests: `roloma launch --headless --record BAG` on the test's private
domain, every process stopped at the end."""
import contextlib
import os
import signal
import sys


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


def stop(launcher) -> int:
    """Ctrl-C to the launcher (the recording is finalised); its exit code."""
    os.killpg(launcher.popen.pid, signal.SIGINT)
    return launcher.popen.wait(60)
