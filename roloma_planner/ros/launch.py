"""`roloma launch`: the whole system as separate processes on an isolated DDS domain.

Starts the recorder (with --record, first, so it sees everything), the host monitor (when the machine
itself stalled: `host_latency`), the simulator node (physics, controller and mode switcher), the
reference streamer and the planner node; streams their output with prefixes; Ctrl-C or
SIGTERM stops them in reverse order (the recorder last, so the log is finalised). The domain is
`$ROS_DOMAIN_ID` if set, else config/system.yaml `domain_id`; discovery stays on this machine.
"""
from __future__ import annotations

import os
import signal
import sys
import time
from pathlib import Path

from ..config import load_config
from ..processes import ProcessGroup, isolated_ros_env

RECORDER_READY_S = 30.0   # [s] wait at most this long for the recorder to subscribe to the state topics
STREAMER_DDS_ENV = {"RMW_FASTRTPS_PUBLICATION_MODE": "ASYNCHRONOUS"}


def system_domain(cfg: dict | None = None) -> int:
    cfg = cfg if cfg is not None else load_config("system")
    return int(os.environ.get("ROS_DOMAIN_ID", cfg.get("domain_id", 42)))


def launch(headless: bool = True, record: str | None = None, config: str = "system", sim_args: list[str] = (),
           ready_timeout: float = 120.0, until=None, sim_rtf: float | None = None) -> int:
    """Run the system until Ctrl-C / SIGTERM (or until `until()` returns True). Returns 0 on a clean stop.
    sim_rtf: the simulator's pace (simulated s per wall s; default config simulator.real_time_factor)."""
    cfg = load_config(config)
    rtf = float(cfg.get("simulator", {}).get("real_time_factor", 1.0) if sim_rtf is None else sim_rtf)
    if not (0.01 <= rtf <= 100.0):
        print(f"[launch] error: --sim-rtf {rtf} outside 0.01..100", file=sys.stderr)
        return 2
    env = isolated_ros_env(system_domain(cfg))
    if headless:
        env.setdefault("MUJOCO_GL", "egl")
    # single-threaded BLAS in IPOPT/MUMPS: on two shared cores a second thread only doubles the CPU time
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    group = ProcessGroup(env, echo=sys.stdout)
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    print(f"[launch] ROS_DOMAIN_ID={env['ROS_DOMAIN_ID']} (localhost only); config {config}", flush=True)
    procs = []
    try:
        if record:
            if Path(record).exists():
                print(f"[launch] error: {record} exists", file=sys.stderr)
                return 2
            rec = group.start_python("recorder", "roloma_planner.ros.recorder", str(record))
            procs.append(rec)
            if not group.wait_for_line(rec, "recording to", 30):
                raise RuntimeError("recorder did not start")
        if cfg.get("host_monitor", {}).get("enabled", True):
            mon = group.start_python("host", "roloma_planner.ros.host_monitor", "--ros-args", "-p", f"config:={config}")
            procs.append(mon)
            if not group.wait_for_line(mon, "host monitor ready", 30):
                raise RuntimeError("the host monitor did not start:\n" + "\n".join(mon.lines[-20:]))
        sim = group.start_python("sim", "roloma_sim.node", "--ros-args", "-p", "realtime:=true",
                                 "-p", f"real_time_factor:={rtf}", *sim_args)
        # asynchronous DDS writes: publish() hands the sample to FastDDS's sender thread and returns.
        # (Every process's DDS threads run SCHED_FIFO 1 - the planner's too: with them at batch priority a
        # client leaving the domain during a stream held the sender thread, and so every reader's samples,
        # back ~330 ms; synchronously, publish() itself blocked 150 ms.)
        # (UDP-only for the streamer was tried: publish() no longer blocked, but lost datagrams left the
        # simulator without samples for up to 0.5 s until reliable repair; shared memory stays.)
        # every node on the simulator's clock (/clock): stamps and waits are in simulated time
        streamer = group.start_python("streamer", "roloma_planner.ros.streamer", "--ros-args",
                                      "-p", f"config:={config}", "-p", "use_sim_time:=true", env=STREAMER_DDS_ENV)
        planner = group.start_python("planner", "roloma_planner.ros.planner_node", "--ros-args",
                                     "-p", f"config:={config}", "-p", "use_sim_time:=true")
        procs += [sim, streamer, planner]
        for p, text in ((planner, "planner ready"), (streamer, "streamer ready"), (sim, "ready")):
            if not group.wait_for_line(p, text, ready_timeout):
                raise RuntimeError(f"{p.name} did not become ready:\n" + "\n".join(p.lines[-20:]))
        if record:
            # "ready" includes the recorder: the system's state topics are subscribed (and the latched mode
            # received) before anyone can change them
            T = cfg["topics"]
            keys = ["mode", "joint_states", "odom", "reference", "planner_status"]
            keys += ["host_latency"] if cfg.get("host_monitor", {}).get("enabled", True) else []
            wanted = [f"recording {T[k]} " for k in keys]
            deadline = time.monotonic() + RECORDER_READY_S
            while not stop["flag"] and rec.alive() and time.monotonic() < deadline:
                if all(any(w in line for line in rec.lines) for w in wanted):
                    break
                time.sleep(0.05)
            else:
                if not stop["flag"]:
                    missing = [w.split()[1] for w in wanted if not any(w in line for line in rec.lines)]
                    print(f"[launch] warning: the recorder has not subscribed to {missing} yet", flush=True)
        print(f"[launch] system ready (simulator at {rtf:g}x real time)", flush=True)
        scanned = len(sim.lines)
        while not stop["flag"]:
            n_lines = len(sim.lines)
            new, scanned = sim.lines[scanned:n_lines], n_lines
            for line in new:
                if "slow: simulating at" in line:
                    print("[launch] warning: the simulator is below its real-time target "
                          f"({line.split('slow: ', 1)[1][:60]}...): tasks stay correct (they run in simulated "
                          "time) but take longer in wall time", flush=True)
            dead = [p for p in procs if not p.alive()]
            if dead:
                print(f"[launch] {dead[0].name} exited with {dead[0].popen.returncode}; stopping", flush=True)
                break
            if until is not None and until():
                break
            time.sleep(0.1)
    except RuntimeError as e:
        print(f"[launch] error: {e}", file=sys.stderr)
        return 1
    finally:
        # reverse order: planner, sim, then the recorder
        for p in reversed(procs):
            sub = ProcessGroup(env)
            sub.procs = [p]
            sub.stop(timeout=10.0)
        group.stop(timeout=5.0)
        for s, h in old.items():
            signal.signal(s, h)
        print("[launch] stopped", flush=True)
    return 0
