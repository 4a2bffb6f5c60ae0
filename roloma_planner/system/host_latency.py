"""Is it the host? A witness of the machine's own scheduling latency, to tell a stall of our software
from a stall of the (virtual) machine it runs on.

`native/host_latency_witness.c` runs a SCHED_FIFO 99 thread pinned to every CPU, waking every 250 µs,
and reports each wake-up later than 500 µs, from the thread's previous wake-up, as a *silent
interval* of that CPU: time in which a top-priority thread on it was due but not seen to run. Where
every CPU is silent at once, no process on the machine could run: a *machine stall*, which on a
virtual machine is the hypervisor pausing or throttling it (on the 2-vCPU CI machine, idle: stalls
over 10 ms twice a minute, the worst 85 ms in 2 minutes; `roloma bench latency`).
Execution runs in simulated time, so such stalls no longer change what the robot does; the witness is a
diagnostic (`roloma bench latency`, or `host_monitor.enabled` in config/system.yaml).

Times are CLOCK_REALTIME seconds, the clock of ROS header stamps. No ROS here; the ROS adapter is
`roloma_planner.ros.nodes.host_monitor`.
"""
from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

from roloma_planner.config import cache_dir

SOURCE = Path(__file__).parent / "native" / "host_latency_witness.c"
PERIOD_US = 250       # [µs] wake-up period of each CPU's witness thread
THRESHOLD_US = 500    # [µs] a later wake-up is reported as a silent interval

Interval = tuple[float, float]


def witness_binary() -> Path:
    """The compiled witness, built once per source version into `cache_dir()/bin` (~0.2 s with gcc)."""
    src = SOURCE.read_bytes()
    cc = os.environ.get("CC") or shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        raise RuntimeError("the host latency witness needs a C compiler (gcc); `make install` installs it")
    key = hashlib.sha256(src + cc.encode()).hexdigest()[:16]
    out = cache_dir() / "bin" / f"host_latency_witness-{key}"
    if not out.exists():
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=".witness-")
        os.close(fd)
        try:
            subprocess.run([cc, "-O2", "-Wall", "-pthread", "-o", tmp, str(SOURCE)], check=True,
                           capture_output=True, text=True)
            os.chmod(tmp, 0o755)
            os.replace(tmp, out)          # atomic: concurrent builders cannot leave a partial binary
        except subprocess.CalledProcessError as e:
            raise RuntimeError(f"compiling {SOURCE.name} failed:\n{e.stderr}") from e
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return out


@dataclass
class WitnessLog:
    """What the witness reported: per CPU its silent intervals, and up to when it was known alive."""

    cpus: int = 0
    period_us: int = PERIOD_US
    threshold_us: int = THRESHOLD_US
    scheduling: str = ""
    silent: dict[int, list[Interval]] = field(default_factory=dict)
    alive_until: float = 0.0

    @property
    def realtime(self) -> bool:
        """Only a SCHED_FIFO witness measures the machine (a normal one measures the load)."""
        return self.scheduling.startswith("SCHED_FIFO")

    def feed(self, line: str) -> tuple[int, float, float] | None:
        """Parse one output line; returns (cpu, t0, t1) for a silent interval, else None."""
        parts = line.split()
        if not parts:
            return None
        if parts[0] == "W":
            self.cpus, self.period_us, self.threshold_us = int(parts[1]), int(parts[2]), int(parts[3])
            self.scheduling = " ".join(parts[4:])
            self.silent = {c: self.silent.get(c, []) for c in range(self.cpus)}
        elif parts[0] == "H":
            self.alive_until = max(self.alive_until, float(parts[1]))
        elif parts[0] == "S":
            cpu, t0, t1 = int(parts[1]), float(parts[2]), float(parts[3])
            self.silent.setdefault(cpu, []).append((t0, t1))
            self.alive_until = max(self.alive_until, t1)
            return cpu, t0, t1
        return None

    def machine_stalls(self) -> list[Interval]:
        return machine_stalls(self.silent, self.cpus) if self.realtime else []


def merge(intervals: list[Interval]) -> list[Interval]:
    """The union of intervals, as sorted disjoint intervals."""
    out: list[list[float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _intersect(x: list[Interval], y: list[Interval]) -> list[Interval]:
    """Intersection of two sorted, disjoint interval lists."""
    out, i, j = [], 0, 0
    while i < len(x) and j < len(y):
        a, b = max(x[i][0], y[j][0]), min(x[i][1], y[j][1])
        if a < b:
            out.append((a, b))
        if x[i][1] < y[j][1]:
            i += 1
        else:
            j += 1
    return out


def machine_stalls(silent: dict[int, list[Interval]], cpus: int) -> list[Interval]:
    """Intervals in which every one of `cpus` CPUs was silent (a CPU without reports never was)."""
    if cpus <= 0 or any(not silent.get(c) for c in range(cpus)):
        return []
    common = merge(silent[0])
    for c in range(1, cpus):
        common = _intersect(common, merge(silent[c]))
    return common


def overlap(t0: float, t1: float, intervals: list[Interval]) -> float:
    """[s] length of [t0, t1] covered by `intervals` (disjoint)."""
    return sum(max(0.0, min(t1, b) - max(t0, a)) for a, b in intervals)


def log_from_messages(messages: list[dict]) -> tuple[WitnessLog, list[Interval]]:
    """A WitnessLog rebuilt from recorded host monitor messages (JSON-decoded; format in
    `roloma_planner.ros.nodes.host_monitor`), and the union of their windows (where the witness ran)."""
    log = WitnessLog()
    windows: list[Interval] = []
    for m in messages:
        log.cpus, log.scheduling = int(m["cpus"]), str(m["scheduling"])
        log.period_us, log.threshold_us = int(m["period_us"]), int(m["threshold_us"])
        for c, a, b in m["silent"]:
            log.silent.setdefault(int(c), []).append((float(a), float(b)))
        a, b = m["window"]
        if windows and a <= windows[-1][1] + 1e-6:
            windows[-1] = (windows[-1][0], max(windows[-1][1], b))
        else:
            windows.append((a, b))
        log.alive_until = max(log.alive_until, b)
    return log, windows


class Witness:
    """Run the witness in the background: `with Witness() as w: ...; w.log` (a live WitnessLog).
    `on_silent(cpu, t0, t1)` is called from the reader thread for every report."""

    def __init__(self, period_us: int = PERIOD_US, threshold_us: int = THRESHOLD_US, on_silent=None):
        self.args = [str(witness_binary()), str(int(period_us)), str(int(threshold_us))]
        self.on_silent = on_silent
        self.log = WitnessLog()
        self.lock = threading.Lock()
        self.proc: subprocess.Popen | None = None
        self.started = threading.Event()

    def start(self) -> "Witness":
        from roloma_planner.system.processes import terminate_with_parent

        self.proc = subprocess.Popen(self.args, stdout=subprocess.PIPE, text=True, bufsize=1,
                                     preexec_fn=terminate_with_parent())
        threading.Thread(target=self._read, name="witness-reader", daemon=True).start()
        try:
            ok = self.started.wait(5.0)
        except BaseException:               # Ctrl-C while it starts: leave no witness running
            self.stop()
            raise
        if not ok:
            self.stop()
            raise RuntimeError("the host latency witness did not start")
        return self

    def _read(self) -> None:
        for line in self.proc.stdout:
            with self.lock:
                rep = self.log.feed(line)
            if line.startswith("W"):
                self.started.set()
            if rep is not None and self.on_silent is not None:
                self.on_silent(*rep)

    def alive(self) -> bool:
        return self.proc is not None and self.proc.poll() is None

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(2.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()

    def __enter__(self) -> "Witness":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()
