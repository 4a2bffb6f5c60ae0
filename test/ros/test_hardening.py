"""One bad request must never take the system down. Against `roloma launch --headless --record`:
- the adversary (test/ros/nodes/adversary.py): every task parameter of every task as null, a string,
  NaN, Infinity, [] and an object, bad solver options, sizes over the limits, malformed files for
  /roloma/analyze: each answered with a reason that names the field, never an internal error; the
  oversized request refused at once; every node still serving;
- the planner killed with SIGKILL in the middle of a request: the caller is told, the launcher restarts
  it (and says why on /rosout), the next request is planned, executed and done, and the recording stays
  readable and continuous."""
from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]
RATE = 25.0


def _pid_of(module: str, domain: int) -> int | None:
    """The pid of `python -m module` running on ROS domain `domain` (from /proc)."""
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            cmd = open(f"/proc/{d}/cmdline", "rb").read().split(b"\0")
            env = open(f"/proc/{d}/environ", "rb").read().split(b"\0")
        except OSError:
            continue
        if module.encode() in cmd and f"ROS_DOMAIN_ID={domain}".encode() in env:
            return int(d)
    return None


@pytest.fixture(scope="module")
def hardened(tmp_path_factory):
    from roloma_planner.ros.client import call_task
    from test.conftest import DOMAIN_ID
    from test.ros.launched import launched_system, stop
    from test.ros.nodes.adversary import run as adversary
    from test.ros.test_system import PlannerStateWatch

    bag = tmp_path_factory.mktemp("hardening") / "bag"
    out = {}
    with launched_system(bag) as launcher:
        out["adversary"] = adversary(DOMAIN_ID)
        out["time_limited"] = call_task("turn_wheel", rate_hz=RATE, execute=False, domain=DOMAIN_ID,
                                        params={"solver_options": {"max_wall_time": 0.3}})
        # the planner dies (SIGKILL) while it solves a request
        pid = _pid_of("roloma_planner.ros.nodes.planner", DOMAIN_ID)
        assert pid is not None
        th = threading.Thread(target=lambda: out.__setitem__("killed_request", call_task(
            "turn_wheel", objective="robust", rate_hz=RATE, wait=True, timeout=300, domain=DOMAIN_ID)))
        with PlannerStateWatch(DOMAIN_ID) as watch:
            watch.seen.clear()
            th.start()
            assert watch.wait_for(("planning",), 60), watch.seen
        time.sleep(1.0)                                 # well inside the solve
        out["killed_pid"] = pid
        os.kill(pid, signal.SIGKILL)
        th.join(120)
        n_ready = lambda: sum("planner ready" in ln for ln in launcher.lines)  # noqa: E731
        deadline = time.monotonic() + 120
        while n_ready() < 2 and time.monotonic() < deadline:
            time.sleep(0.1)
        out["restarted"] = n_ready() >= 2
        out["after"] = call_task("pull_lever", rate_hz=RATE, wait=True, timeout=300, domain=DOMAIN_ID)
        out["new_pid"] = _pid_of("roloma_planner.ros.nodes.planner", DOMAIN_ID)
        assert stop(launcher) == 0
        yield bag, out, launcher.lines


def test_every_bad_input_gets_a_reason_naming_the_field(hardened):
    _, out, lines = hardened
    adv = out["adversary"]
    print(f"adversary: {adv['cases']} cases, {adv['answered_with_reason']} answered with a reason, "
          f"nodes alive {adv['nodes_alive']}")
    assert adv["cases"] >= 300
    assert not adv["failures"], adv["failures"][:5]
    assert adv["nodes_alive"]
    big = [r for r in adv["results"] if r["name"] in ("params_json 200 kB", "task name 10 kB")]
    assert len(big) == 2 and all(r["seconds"] < 5.0 for r in big), big      # refused at once
    assert not any("exited with" in ln for ln in lines[: len(lines)] if "planner" not in ln), \
        [ln for ln in lines if "exited with" in ln]


def test_solve_bounded_in_wall_time(hardened):
    r = hardened[1]["time_limited"]
    assert not r["success"] and r["reason"].startswith("time limit"), r


def test_planner_killed_mid_request_comes_back(hardened):
    bag, out, lines = hardened
    killed = out["killed_request"]
    assert not killed["success"] and "went away" in killed["reason"], killed
    assert out["restarted"], [ln for ln in lines if "launch]" in ln][-10:]
    assert any("restarting planner exited with -9" in ln for ln in lines)
    assert out["new_pid"] not in (None, out["killed_pid"])
    after = out["after"]
    assert after["success"] and after["executed"] and after["outcome"]["done"], after
    # nothing else was restarted or stopped
    assert not any("left down" in ln or ("restarting" in ln and "planner" not in ln) for ln in lines)


def test_recording_readable_and_continuous_through_the_restart(hardened):
    from roloma_planner.ros.bag import read_messages

    bag, out, _ = hardened
    log_t = [t * 1e-9 for _, t, _ in read_messages(bag, ["/clock"])]
    gaps = np.diff(log_t)
    print(f"/clock in the recording: {len(log_t)} messages, largest gap {gaps.max():.3f} s")
    assert len(log_t) > 1000 and gaps.max() < 2.0          # the recorder kept recording throughout
    logs = [m.msg for _, _, m in read_messages(bag, ["/rosout"]) if m.name == "roloma_planner"]
    assert any("restarted by the launcher: planner exited with -9" in m for m in logs), logs[-10:]
    outcomes = [m for _, _, m in read_messages(bag, ["/roloma/task_outcome"])]
    assert len(outcomes) == 1                                 # the lever; nothing ran from the killed request
