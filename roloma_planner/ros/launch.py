"""`roloma launch`: the whole system as separate, supervised processes on an isolated DDS domain.

Starts the recorder (with --record, first, so it sees everything), the host monitor (if enabled: when
the machine itself stalled, `host_latency`), the simulator node (physics, controller and mode
switcher), the reference streamer and the planner node; streams their output with prefixes.

Supervision (like launch's `respawn`): a planner, streamer or host monitor that dies is restarted, at
most `MAX_RESTARTS` times within `RESTART_WINDOW_S`; past that it is reported and left down. The
restarted node logs why it was restarted (on /rosout, which is recorded). It never takes the other
processes down. The simulator holds the world state, so it is restarted only on request (SIGUSR1 to the
launcher). The recorder keeps recording throughout. Ctrl-C or SIGTERM stops everything in reverse order
(the recorder last, so the log is finalised). The domain is `$ROS_DOMAIN_ID` if set, else
config/system.yaml `domain_id`; discovery stays on this machine.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from roloma_planner.ros.settings import SystemSettings, load_system_settings
from roloma_planner.system.processes import ManagedProcess, ProcessGroup, isolated_ros_env

RECORDER_READY_S = 30.0   # [s] wait at most this long for the recorder to subscribe to the state topics
STREAMER_DDS_ENV = {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}
MAX_RESTARTS = 3          # restarts of one process within RESTART_WINDOW_S before it is left down
RESTART_WINDOW_S = 300.0  # [s]
RESTARTED_ENV = "ROLOMA_RESTARTED"   # set for a restarted process: why (its node logs it on /rosout)


def system_domain(cfg: SystemSettings | None = None) -> int:
    """$ROS_DOMAIN_ID, else config/system.yaml domain_id."""
    cfg = cfg if cfg is not None else load_system_settings()
    return int(os.environ.get("ROS_DOMAIN_ID", cfg.domain_id))


@dataclass
class Member:
    """One supervised process: how to start it, its readiness line and whether it respawns."""

    name: str
    module: str
    args: tuple[str, ...]
    ready: str
    respawn: bool
    env: dict = field(default_factory=dict)
    proc: ManagedProcess | None = None
    restarts: list[float] = field(default_factory=list)
    down: bool = False


class Supervisor:
    """Starts members, restarts the ones that die (see the module docstring), stops all in reverse."""

    def __init__(self, group: ProcessGroup):
        self.group = group
        self.members: list[Member] = []

    def start(self, m: Member, why: str = "") -> ManagedProcess:
        env = dict(m.env, **({RESTARTED_ENV: why} if why else {}))
        m.proc = self.group.start_python(m.name, m.module, *m.args, env=env)
        if m not in self.members:
            self.members.append(m)
        return m.proc

    def check(self, restart_sim: bool = False) -> None:
        """Restart what died (and may), report what stays down."""
        now = time.monotonic()
        for m in self.members:
            if m.down or m.proc is None or m.proc.alive():
                continue
            code = m.proc.popen.returncode
            if not m.respawn and not (m.name == "sim" and restart_sim):
                m.down = True
                hint = " (send SIGUSR1 to the launcher to restart it)" if m.name == "sim" else ""
                print(f"[launch] {m.name} exited with {code}; left down{hint}; the others keep running", flush=True)
                continue
            m.restarts = [t for t in m.restarts if now - t < RESTART_WINDOW_S]
            if len(m.restarts) >= MAX_RESTARTS:
                m.down = True
                print(f"[launch] {m.name} exited with {code} again: {len(m.restarts)} restarts within "
                      f"{RESTART_WINDOW_S:.0f} s, left down; the others keep running", flush=True)
                continue
            m.restarts.append(now)
            why = f"{m.name} exited with {code}; restart {len(m.restarts)} of at most {MAX_RESTARTS}"
            print(f"[launch] restarting {why}", flush=True)
            self.start(m, why)

    def revive(self, name: str) -> None:
        """Restart a member that is left down (on request)."""
        for m in self.members:
            if m.name == name and (m.proc is None or not m.proc.alive()):
                m.down = False
                print(f"[launch] restarting {name} on request", flush=True)
                self.start(m, f"{name} restarted on request")

    def stop(self, env: dict) -> None:
        for m in reversed(self.members):     # the recorder (first started) last: the log is finalised
            if m.proc is not None:
                sub = ProcessGroup(env)
                sub.procs = [m.proc]
                sub.stop(timeout=10.0)


def _members(cfg: SystemSettings, config: str, record: str | None, rtf: float, sim_args) -> list[Member]:
    ms = []
    if record:
        ms.append(Member("recorder", "roloma_planner.ros.nodes.recorder", (str(record),), "recording to", False))
    if cfg.host_monitor.enabled:
        ms.append(Member("host", "roloma_planner.ros.nodes.host_monitor", ("--ros-args", "-p", f"config:={config}"),
                         "host monitor ready", True))
    ms.append(Member("sim", "roloma_planner.ros.nodes.simulator", ("--ros-args", "-p", "realtime:=true", "-p",
                                                f"real_time_factor:={rtf}", "-p", f"config:={config}", *sim_args),
                     "ready", False))
    # every node on the simulator's clock (/clock): stamps and waits are in simulated time. The streamer's
    # DDS writes are asynchronous: publish() hands the sample to FastDDS's sender thread and returns.
    ms.append(Member("streamer", "roloma_planner.ros.nodes.streamer", ("--ros-args", "-p", f"config:={config}",
                                                                 "-p", "use_sim_time:=true"),
                     "streamer ready", True, dict(STREAMER_DDS_ENV)))
    ms.append(Member("planner", "roloma_planner.ros.nodes.planner", ("--ros-args", "-p", f"config:={config}",
                                                                    "-p", "use_sim_time:=true"),
                     "planner ready", True))
    return ms


def _wait_for_recorder(cfg: SystemSettings, rec: ManagedProcess, stop: dict) -> None:
    """'ready' includes the recorder: the state topics are subscribed (and the latched mode received)."""
    T = cfg.topics
    keys = ["mode", "joint_states", "odom", "reference", "planner_status"]
    keys += ["host_latency"] if cfg.host_monitor.enabled else []
    wanted = [f"recording {getattr(T, k)} " for k in keys]
    deadline = time.monotonic() + RECORDER_READY_S
    while not stop["flag"] and rec.alive() and time.monotonic() < deadline:
        if all(any(w in line for line in rec.lines) for w in wanted):
            return
        time.sleep(0.05)
    if not stop["flag"]:
        missing = [w.split()[1] for w in wanted if not any(w in line for line in rec.lines)]
        print(f"[launch] warning: the recorder has not subscribed to {missing} yet", flush=True)


def _slow_warnings(sim: ManagedProcess, scanned: int) -> int:
    """Repeat the simulator's 'slow' warnings as the launcher's; returns the lines scanned."""
    n_lines = len(sim.lines)
    for line in sim.lines[scanned:n_lines]:
        if "slow: simulating at" in line:
            print("[launch] warning: the simulator is below its real-time target "
                  f"({line.split('slow: ', 1)[1][:60]}...): tasks stay correct (they run in simulated "
                  "time) but take longer in wall time", flush=True)
    return n_lines


def launch(headless: bool = True, record: str | None = None, config: str = "system", sim_args: list[str] = (),
           ready_timeout: float = 120.0, until=None, sim_rtf: float | None = None) -> int:
    """Run the system until Ctrl-C / SIGTERM (or until `until()` returns True). Returns 0 on a clean stop.
    sim_rtf: the simulator's pace (simulated s per wall s; default config simulator.real_time_factor)."""
    cfg = load_system_settings(config)
    rtf = float(cfg.simulator.real_time_factor if sim_rtf is None else sim_rtf)
    if not (0.01 <= rtf <= 100.0):
        print(f"[launch] error: --sim-rtf {rtf} outside 0.01..100", file=sys.stderr)
        return 2
    if record and Path(record).exists():
        print(f"[launch] error: {record} exists", file=sys.stderr)
        return 2
    env = _launch_env(cfg, headless)
    sup = Supervisor(ProcessGroup(env, echo=sys.stdout))
    flags = {"flag": False, "restart_sim": False}

    def on_signal(signum, frame):
        if signum == signal.SIGUSR1:
            flags["restart_sim"] = True
        else:
            flags["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1)}
    print(f"[launch] ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} (localhost only); config {config}", flush=True)
    try:
        _start_members(sup, cfg, config, record, rtf, sim_args, ready_timeout, flags)
        _supervise(sup, flags, until)
    except RuntimeError as e:
        print(f"[launch] error: {e}", file=sys.stderr)
        return 1
    finally:
        sup.stop(env)
        sup.group.stop(timeout=5.0)
        for s, h in old.items():
            signal.signal(s, h)
        print("[launch] stopped", flush=True)
    return 0


def _launch_env(cfg, headless: bool) -> dict:
    """The members' environment: the system's isolated ROS domain (localhost only), EGL when headless,
    single-threaded BLAS."""
    env = isolated_ros_env(system_domain(cfg))
    if headless:
        env.setdefault("MUJOCO_GL", "egl")
    # single-threaded BLAS in IPOPT/MUMPS: on two shared cores a second thread only doubles the CPU time
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    return env


def _start_members(sup: Supervisor, cfg, config: str, record: str | None, rtf: float, sim_args,
                   ready_timeout: float, flags: dict) -> None:
    """Start every member and wait until each is ready (recorder and host monitor within 30 s, the others
    within `ready_timeout` [s]); RuntimeError with the member's last lines if one is not."""
    for m in _members(cfg, config, record, rtf, sim_args):
        p = sup.start(m)
        if m.name in ("recorder", "host") and not sup.group.wait_for_line(p, m.ready, 30):
            raise RuntimeError(f"{m.name} did not start:\n" + "\n".join(p.lines[-20:]))
    for m in reversed(sup.members):
        if m.name not in ("recorder", "host") and not sup.group.wait_for_line(m.proc, m.ready, ready_timeout):
            raise RuntimeError(f"{m.name} did not become ready:\n" + "\n".join(m.proc.lines[-20:]))
    if record:
        _wait_for_recorder(cfg, sup.members[0].proc, flags)
    print(f"[launch] system ready (simulator at {rtf:g}x real time)", flush=True)
    if rtf < 1.0:
        print(f"[launch] warning: the simulator is paced below real time on purpose ({rtf:g}x, --sim-rtf or "
              f"simulator.real_time_factor): every motion takes {1.0 / rtf:.3g}x its duration in wall time",
              flush=True)


def _supervise(sup: Supervisor, flags: dict, until) -> None:
    """Until a stop signal (`flags["flag"]`) or `until()`: revive the simulator on SIGUSR1 (if it is left
    down), restart members that died (`sup.check`), repeat the simulator's slow warnings."""
    sim = next(m for m in sup.members if m.name == "sim")
    scanned = len(sim.proc.lines)
    while not flags["flag"]:
        scanned = _slow_warnings(sim.proc, scanned) if sim.proc is not None else scanned
        if flags["restart_sim"]:
            flags["restart_sim"] = False
            sup.revive("sim")
            scanned = 0
        sup.check()
        if until is not None and until():
            break
        time.sleep(0.1)
