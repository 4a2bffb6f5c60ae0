"""Process management without ROS: children die with their parent; scheduling helpers set what they say
and give the caller its scheduling back. Each case runs in a fresh interpreter so pytest's own
scheduling is never touched."""
import signal
import subprocess
import sys
import textwrap
import time

from test.conftest import REPO_ROOT as ROOT


def _python(code: str, timeout: float = 30.0) -> str:
    out = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], cwd=ROOT, capture_output=True, text=True,
                         timeout=timeout)
    assert out.returncode == 0, out.stderr
    return out.stdout


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_children_get_sigterm_when_the_parent_is_killed():
    parent = subprocess.Popen([sys.executable, "-c", textwrap.dedent("""
        import sys, time
        from roloma_planner.system.processes import ProcessGroup
        g = ProcessGroup({"PATH": "/usr/bin:/bin"})
        p = g.start("sleeper", ["sleep", "120"])
        print(p.popen.pid, flush=True)
        time.sleep(120)
        """)], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
        assert _alive(child)
        parent.send_signal(signal.SIGKILL)       # no cleanup code runs in the parent
        parent.wait(10)
        deadline = time.monotonic() + 5.0
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), "the child outlived its killed parent"
    finally:
        parent.kill()


def test_realtime_children_gives_new_threads_fifo_and_restores_the_caller():
    out = _python("""
        import os, threading
        from roloma_planner.system.processes import realtime_children
        before = os.sched_getscheduler(0)
        seen = {}
        with realtime_children(1) as switched:
            t = threading.Thread(target=lambda: seen.update(policy=os.sched_getscheduler(0),
                                                             prio=os.sched_getparam(0).sched_priority))
            t.start(); t.join()
        print(switched, before == os.sched_getscheduler(0), seen["policy"] == os.SCHED_FIFO, seen["prio"],
              seen["policy"] == before)
        """)
    switched, restored, fifo, prio, unchanged = out.split()
    assert restored == "True"
    if switched == "True":                # permitted here (root / CAP_SYS_NICE)
        assert fifo == "True" and prio == "1"
    else:                                 # refused: nothing changes
        assert unchanged == "True"


def test_realtime_off_switch_and_background_batch():
    out = _python("""
        import os
        os.environ["ROLOMA_REALTIME"] = "0"
        from roloma_planner.system.processes import background, realtime
        how = realtime(5)
        fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
        batch = background("batch")
        print(how.startswith("normal"), fifo, batch, os.sched_getscheduler(0) == os.SCHED_BATCH)
        """)
    off, fifo, batch, is_batch = out.split()
    assert off == "True" and fifo == "False"
    assert batch == "SCHED_BATCH" and is_batch == "True"
