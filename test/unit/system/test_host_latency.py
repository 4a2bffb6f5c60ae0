"""The host latency witness: interval arithmetic, and that it tells a machine-wide stall (the process
frozen, as a paused VM freezes every CPU) from one busy CPU."""
import os
import signal
import subprocess
import sys
import time

import pytest

from roloma_planner.system.host_latency import Witness, WitnessLog, log_from_messages, machine_stalls, overlap


def _flat(intervals):
    return [t for interval in intervals for t in interval]


def test_machine_stalls_need_every_cpu():
    silent = {0: [(1.0, 1.05), (2.0, 2.01)], 1: [(1.02, 1.08), (3.0, 3.1)]}
    assert _flat(machine_stalls(silent, 2)) == pytest.approx(_flat([(1.02, 1.05)]))
    assert machine_stalls(silent, 3) == []                       # CPU 2 was never silent
    assert machine_stalls({0: [(0.0, 1.0)], 1: []}, 2) == []
    # overlapping reports of one CPU are merged first
    assert _flat(machine_stalls({0: [(0.0, 0.5), (0.4, 1.0)], 1: [(0.2, 0.9)]}, 2)) == pytest.approx([0.2, 0.9])


def test_log_from_messages_joins_windows():
    msgs = [{"cpus": 2, "scheduling": "SCHED_FIFO 99", "period_us": 250, "threshold_us": 500,
             "window": [0.0, 0.5], "silent": [[0, 0.1, 0.2], [1, 0.15, 0.3]]},
            {"cpus": 2, "scheduling": "SCHED_FIFO 99", "period_us": 250, "threshold_us": 500,
             "window": [0.5, 1.0], "silent": []},
            {"cpus": 2, "scheduling": "SCHED_FIFO 99", "period_us": 250, "threshold_us": 500,
             "window": [2.0, 2.5], "silent": []}]
    log, windows = log_from_messages(msgs)
    assert windows == [(0.0, 1.0), (2.0, 2.5)]
    assert _flat(log.machine_stalls()) == pytest.approx([0.15, 0.2])
    assert WitnessLog(cpus=2, scheduling="normal (SCHED_FIFO refused)", silent=log.silent).machine_stalls() == []


_SPIN = """import os, sys, time
os.sched_setaffinity(0, {0})
os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
start, end = time.time(), time.monotonic() + float(sys.argv[1])
while time.monotonic() < end:
    pass
print(start, flush=True)
os._exit(0)                     # (no interpreter teardown at top priority)
"""


def _spin_on_cpu0(seconds: float) -> float:
    """A SCHED_FIFO 99 busy loop on CPU 0 in a small child process (CPU 0's witness, same priority, cannot run);
    returns when it started [s, CLOCK_REALTIME]. (A fresh process, not a fork of this big one.)"""
    out = subprocess.run([sys.executable, "-c", _SPIN, str(seconds)], capture_output=True, text=True, timeout=30,
                         check=True)
    return float(out.stdout)


def _trial(w: Witness) -> tuple[float, float, float, float]:
    """Freeze the witness ~60 ms, then keep CPU 0 busy 60 ms; returns (machine stall during the freeze, how long
    the freeze was, CPU 0 silent during the busy loop, machine stall during the busy loop) [s]. (The freeze's
    length is measured: this process's sleep between SIGSTOP and SIGCONT can overrun, by more on a loaded host.)"""
    time.sleep(0.3)
    # every witness thread frozen for 60 ms: what a hypervisor pausing the VM looks like
    t_freeze = time.time()
    os.kill(w.proc.pid, signal.SIGSTOP)
    time.sleep(0.06)
    os.kill(w.proc.pid, signal.SIGCONT)
    freeze = time.time() - t_freeze
    time.sleep(0.2)
    # one CPU monopolised for 60 ms, the others free
    t_busy = _spin_on_cpu0(0.06)
    time.sleep(0.2)
    with w.lock:
        stalls = w.log.machine_stalls()
        cpu0 = list(w.log.silent[0])
    return (overlap(t_freeze - 0.005, t_freeze + freeze + 0.04, stalls), freeze,
            overlap(t_busy - 0.005, t_busy + 0.1, cpu0), overlap(t_busy - 0.005, t_busy + 0.1, stalls))


def test_witness_tells_a_frozen_machine_from_a_busy_cpu():
    assert os.cpu_count() > 1, "telling one busy CPU from a stalled machine needs two"
    # up to 3 trials: the host itself stalls this VM ~2 times a minute (> 10 ms), which, landing in a
    # trial's 100 ms windows, changes what the witness should see; a wrong classification fails every trial
    trials = []

    # A busy CPU is told from a stall by the other CPU being seen running for most of that time, not all of it:
    # this VM's host often runs its second vCPU late while the first spins (CPU 1 silent 7-39 ms of CPU 0's
    # ~60 ms in trials here), which the witness rightly reports; a freeze silences every CPU for all of it.
    def failed(frozen, freeze, cpu0_busy, stalled_busy) -> list[str]:
        checks = {"the freeze is a machine stall of its length": freeze - 0.01 <= frozen <= freeze + 0.015,
                  "CPU 0 was silent while monopolised": cpu0_busy >= 0.05,
                  "... the machine, for most of it, was not": stalled_busy < 0.5 * cpu0_busy}
        return [what for what, ok in checks.items() if not ok]

    with Witness() as w:
        assert w.log.cpus == os.cpu_count() and w.log.realtime, w.log.scheduling
        for _ in range(3):
            trials.append(_trial(w))
            if not failed(*trials[-1]):
                break
    assert not failed(*trials[-1]), (failed(*trials[-1]), trials)
