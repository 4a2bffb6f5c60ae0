"""Start and stop groups of processes on an isolated ROS 2 domain (used by the launcher and tests).

No rclpy here: this module only prepares environments and manages child processes.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import IO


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
                                 stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL, text=True,
                                 start_new_session=True, bufsize=1)
        mp = ManagedProcess(name, popen)

        def pump() -> None:
            assert popen.stdout is not None
            for line in popen.stdout:
                mp.lines.append(line.rstrip("\n"))
                if self.echo is not None:
                    self.echo.write(f"[{name}] {line}")
                    self.echo.flush()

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
