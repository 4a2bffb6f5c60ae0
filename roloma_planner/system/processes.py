"""Start and stop groups of processes on an isolated ROS 2 domain (used by the launcher and tests).

No rclpy here: this module only prepares environments and manages child processes.
"""
from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO


def realtime(priority: int) -> str:
    """Give the calling thread (and the threads it starts later) SCHED_FIFO `priority`; where that is not
    permitted (no CAP_SYS_NICE, or a container without a real-time budget) fall back to the highest
    CFS priority allowed. ROLOMA_REALTIME=0 skips both. Returns what was obtained, for the log."""
    if os.environ.get("ROLOMA_REALTIME", "1") == "0":
        return "normal (ROLOMA_REALTIME=0)"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return f"SCHED_FIFO {priority}"
    except (AttributeError, PermissionError, OSError) as e:
        why = e.strerror if isinstance(e, OSError) else str(e)
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)      # per thread on Linux
        return f"nice -10 (SCHED_FIFO refused: {why})"
    except (AttributeError, PermissionError, OSError):
        return f"normal (SCHED_FIFO refused: {why}; nice -10 refused)"


@contextlib.contextmanager
def realtime_children(priority: int = 1):
    """Threads started inside the block (DDS's: wrap `rclpy.init` and the first node's creation, where
    rmw_fastrtps creates the participant) get SCHED_FIFO `priority`; the
    calling thread gets its old scheduling back afterwards. Why: FastDDS's shared-memory ports are
    guarded by inter-process mutexes that a reader's receive thread holds while it takes a sample; a
    reader pre-empted there (the recorder, the simulator under load) blocked the real-time streamer's
    publish() for 10-35 ms. At FIFO 1 those threads are never pre-empted by ordinary work, yet stay
    below the streamer (5/10). Where real-time scheduling is refused this does nothing."""
    switched = False
    if os.environ.get("ROLOMA_REALTIME", "1") != "0":
        try:
            old_policy, old_param = os.sched_getscheduler(0), os.sched_getparam(0)
            old_nice = os.getpriority(os.PRIO_PROCESS, 0)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
            switched = True
        except (AttributeError, PermissionError, OSError):
            pass
    try:
        yield switched
    finally:
        if switched:
            os.sched_setscheduler(0, old_policy, old_param)
            os.setpriority(os.PRIO_PROCESS, 0, old_nice)


def background(policy: str, nice: int = 10, batch_nice: int = 0) -> str:
    """Mark the calling thread (and the threads it starts later) as background work, which needs no
    privilege: "batch" (SCHED_BATCH: CPU-bound work that never pre-empts a waking thread; the planner's
    solves) or "nice" (niceness `nice`: ~1/10 of the CPU share at 10; the recorder, whose reader queues
    are deep). A waking time-critical thread (the 400 Hz streamer, the simulator) then gets the CPU
    first, also where real-time scheduling is refused. (SCHED_IDLE starved the recorder's DDS threads so
    much that readers matched late and samples were lost.) `batch_nice`: also this niceness with "batch"
    (the planner: 19, so the simulator, the recorder and the streamer get a core first whenever both
    cores are busy). Returns what was set, for the log."""
    try:
        if policy == "batch":
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
            if batch_nice:
                os.setpriority(os.PRIO_PROCESS, 0, int(batch_nice))
                return f"SCHED_BATCH nice {int(batch_nice)}"
            return "SCHED_BATCH"
        if policy == "nice":
            os.setpriority(os.PRIO_PROCESS, 0, int(nice))      # per thread on Linux
            return f"nice {int(nice)}"
    except (AttributeError, PermissionError, OSError) as e:
        return f"normal ({policy} refused: {e})"
    raise ValueError(f"unknown policy '{policy}' (batch | nice)")


def isolated_ros_env(domain_id: int, base: dict | None = None) -> dict:
    """A copy of `base` (default os.environ) on a private DDS domain that never leaves the machine."""
    if not 0 <= domain_id <= 101:
        raise ValueError("ROS_DOMAIN_ID must be in 0..101 (FastDDS port range on Linux)")
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env.pop("ROS_STATIC_PEERS", None)
    # The ROS wheels' bootstrap re-execs Python with LD_LIBRARY_PATH set; a child that inherits the
    # guard variable but not the library path fails to import rclpy, so let each child bootstrap.
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    return env


def free_domain_id(seed: int | None = None) -> int:
    """A domain id in 30..99 derived from the pid (distinct for concurrent test runs)."""
    return 30 + ((os.getpid() if seed is None else seed) % 70)


def terminate_with_parent():
    """A preexec_fn that has the kernel send the child SIGTERM when its parent dies (Linux
    PR_SET_PDEATHSIG): a test run killed outright (SIGKILL, a closed pipe) leaves no system running.
    The signal follows the parent *thread* that started the child: start groups from a long-lived
    thread. None where prctl is unavailable."""
    try:
        import ctypes

        prctl = ctypes.CDLL(None, use_errno=True).prctl      # resolved here, not in the forked child
    except (OSError, AttributeError):
        return None
    parent = os.getpid()

    def preexec() -> None:
        prctl(1, int(signal.SIGTERM))      # PR_SET_PDEATHSIG
        if os.getppid() != parent:         # the parent died before prctl took effect
            os._exit(1)

    return preexec


@dataclass
class ManagedProcess:
    name: str
    popen: subprocess.Popen
    lines: list[str] = field(default_factory=list)
    _thread: threading.Thread | None = None

    def alive(self) -> bool:
        return self.popen.poll() is None


class ProcessGroup:
    """Child processes, each in its own session, with prefixed output; all stopped on exit.

    `stop()` sends SIGINT (what Ctrl-C would), waits, then SIGTERM and SIGKILL to the whole
    process group, so nothing outlives the group.
    """

    def __init__(self, env: dict, echo: IO[str] | None = None):
        self.env = env
        self.echo = echo
        self.procs: list[ManagedProcess] = []

    def start(self, name: str, argv: list[str], cwd: str | None = None, env: dict | None = None) -> ManagedProcess:
        """Start `argv` (its own session, output pumped with the name as prefix); `env` adds variables."""
        popen = subprocess.Popen(argv, env={**self.env, **(env or {})}, cwd=cwd, stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True, errors="replace",
                                 start_new_session=True, bufsize=1, preexec_fn=terminate_with_parent())
        mp = ManagedProcess(name, popen)

        def pump() -> None:
            # keeps reading whatever happens to the echo (a closed terminal or pipe): a child whose output
            # is no longer read blocks as soon as the pipe is full
            assert popen.stdout is not None
            echo = self.echo
            for line in popen.stdout:
                mp.lines.append(line.rstrip("\n"))
                if echo is not None:
                    try:
                        echo.write(f"[{name}] {line}")
                        echo.flush()
                    except (OSError, ValueError):
                        echo = None

        mp._thread = threading.Thread(target=pump, daemon=True)
        mp._thread.start()
        self.procs.append(mp)
        return mp

    def start_python(self, name: str, module_or_script: str, *args: str, env: dict | None = None) -> ManagedProcess:
        """Run `python -m module` (or a script path ending in .py) with the current interpreter."""
        argv = [sys.executable]
        argv += [module_or_script] if module_or_script.endswith(".py") else ["-m", module_or_script]
        return self.start(name, argv + list(args), env=env)

    def wait_for_line(self, mp: ManagedProcess, text: str, timeout: float) -> bool:
        """True once a line containing `text` was printed; False on timeout or exit."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in mp.lines):
                return True
            if not mp.alive() and mp._thread is not None and not mp._thread.is_alive():
                return any(text in line for line in mp.lines)
            time.sleep(0.05)
        return False

    def stop(self, timeout: float = 10.0) -> dict[str, int | None]:
        """Stop every process (SIGINT, then SIGTERM, then SIGKILL); returns their exit codes."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            running = [p for p in self.procs if p.alive()]
            if not running:
                break
            for p in running:
                try:
                    os.killpg(p.popen.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            for p in running:
                try:
                    p.popen.wait(max(0.0, deadline - time.monotonic()))
                except subprocess.TimeoutExpired:
                    pass
        for p in self.procs:  # reap leftovers of the process groups (grandchildren)
            try:
                os.killpg(p.popen.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            if p._thread is not None:
                p._thread.join(timeout=1.0)
        return {p.name: p.popen.returncode for p in self.procs}

    def __enter__(self) -> "ProcessGroup":
        return self

    def __exit__(self, *exc) -> None:
        self.stop()
