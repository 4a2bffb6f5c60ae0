"""The launcher's supervisor: a process that dies is restarted with the reason in its environment, at most
MAX_RESTARTS times, then reported and left down; one that must not respawn (the simulator) is left down
until revived on request; the others keep running."""
import io
import time
from contextlib import redirect_stdout

import pytest

from roloma_planner.system.processes import ProcessGroup, isolated_ros_env
from roloma_planner.ros.launch import MAX_RESTARTS, RESTARTED_ENV, Member, Supervisor

pytestmark = pytest.mark.timeout(120)


def _script(tmp_path, name, body):
    p = tmp_path / f"{name}.py"
    p.write_text(body)
    return str(p)


def _settle(sup, seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        sup.check()
        time.sleep(0.05)


def test_restart_limit_and_sim_on_request(tmp_path):
    crash = _script(tmp_path, "crash", "import os, sys\nprint('up', os.environ.get('%s', ''), flush=True)\n"
                                       "sys.exit(3)\n" % RESTARTED_ENV)
    steady = _script(tmp_path, "steady", "import time\nprint('up', flush=True)\ntime.sleep(60)\n")
    group = ProcessGroup(isolated_ros_env(0))
    sup = Supervisor(group)
    out = io.StringIO()
    try:
        with redirect_stdout(out):
            planner = Member("planner", crash, (), "up", True)
            sim = Member("sim", crash, (), "up", False)
            other = Member("streamer", steady, (), "up", True)
            for m in (other, planner, sim):
                sup.start(m)
            _settle(sup, 8.0)
            assert planner.down and len(planner.restarts) == MAX_RESTARTS
            assert sim.down and not sim.restarts                # never respawned by itself
            assert other.proc.alive() and not other.restarts     # untouched
            sup.revive("sim")                                   # on request (SIGUSR1 in `roloma launch`)
            time.sleep(1.0)
            assert any("restarted on request" in ln for ln in sim.proc.lines)
        log = out.getvalue()
        assert log.count("restarting planner exited with 3") == MAX_RESTARTS
        assert "planner exited with 3 again" in log and "left down" in log
        assert "sim exited with 3; left down (send SIGUSR1" in log
        # the reason reached the restarted process (its node logs it on /rosout)
        assert planner.proc.lines == [f"up planner exited with 3; restart {MAX_RESTARTS} of at most {MAX_RESTARTS}"]
    finally:
        group.stop(timeout=5.0)
