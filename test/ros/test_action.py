"""The RunTask action on the launched system: feedback in every phase, and cancel while IPOPT solves (it
stops through its intermediate callback) and while the robot moves (the stream stops, the robot returns to
teleop and stands), read from the simulator's recording."""
import math
import threading
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(1500)]
RATE = 25.0


def _goal(run_task, domain, cancel_when=None, **kw) -> dict:
    """Run a goal, recording its feedback; cancel it (like Ctrl-C) when `cancel_when(feedback)` is true."""
    seen, cancel = [], threading.Event()
    stamps = {}

    def on_feedback(fb):
        seen.append((fb.phase, fb.iteration, fb.progress))
        if cancel_when is not None and not cancel.is_set() and cancel_when(fb):
            stamps["cancel"] = time.monotonic()
            cancel.set()

    res = run_task(on_feedback=on_feedback, cancel=cancel, domain=domain, timeout=600, **kw)
    stamps["result"] = time.monotonic()
    res.update(feedback=seen, stamps=stamps)
    return res


@pytest.fixture(scope="module")
def actions(tmp_path_factory):
    from roloma_planner.library.build import build
    from roloma_planner.ros.client import run_task
    from test.conftest import DOMAIN_ID
    from test.ros.launched import Params, launched_system, stop

    bag = tmp_path_factory.mktemp("actions") / "bag"
    # a behaviour library with one plan from the nominal stance, switched on at runtime for the last goal
    library = tmp_path_factory.mktemp("library") / "lib.sqlite"
    assert build("turn_wheel", [(0.0, 0.0, 0.0)], db=library, objective="baseline", params={"rate_hz": RATE},
                 workers=1).planned == 1
    out = {}
    scenarios = {      # name: (cancel when the feedback says, the goal)
        "full": (None, dict(task="turn_wheel")),
        "solve": (lambda fb: fb.phase == "solving" and fb.iteration >= 3, dict(task="pull_lever", objective="robust")),
        "motion": (lambda fb: fb.phase == "executing" and fb.progress >= 0.25, dict(task="turn_wheel")),
        "after": (None, dict(task="turn_wheel", execute=False)),
        "library": (None, dict(task="turn_wheel", execute=False)),
    }
    with launched_system(bag) as launcher:
        for name, (cancel_when, goal) in scenarios.items():
            if name == "after":
                time.sleep(4.0)                   # the robot back in teleop, standing, on the recording
            if name == "library":
                import rclpy

                ctx = rclpy.Context()
                rclpy.init(context=ctx, domain_id=DOMAIN_ID)
                try:
                    params = Params(ctx, "roloma_planner")
                    assert params.set("library", str(library)).successful
                    params.close()
                finally:
                    ctx.try_shutdown()
            out[name] = _goal(run_task, DOMAIN_ID, cancel_when, rate_hz=RATE, **goal)
        stop(launcher)
        yield bag, out


def test_feedback_through_every_phase(actions):
    """A goal run to its end: preparing, solving (IPOPT's iterations), executing (progress in sim time up
    to the end), done; the result carries the judged outcome of what the robot did."""
    _, out = actions
    r = out["full"]
    phases = [p for p, _, _ in r["feedback"]]
    assert r["success"] and r["executed"] and r["outcome"]["done"], r
    for phase in ("preparing", "solving", "executing", "done"):
        assert phase in phases, (phase, sorted(set(phases)))
    assert max(it for p, it, _ in r["feedback"] if p == "solving") >= 3
    progress = [pr for p, _, pr in r["feedback"] if p == "executing"]
    assert progress == sorted(progress) and progress[-1] > 0.9


def test_cancel_while_solving_stops_ipopt(actions):
    """Cancelled during the NLP 3 solve: the planner stops IPOPT at its next iteration, answers at once,
    executes nothing, and serves the next request."""
    _, out = actions
    r = out["solve"]
    assert r["cancelled"] and not r["success"] and "cancelled while planning" in r["reason"], r
    assert r["outcome"] is None and "executing" not in [p for p, _, _ in r["feedback"]]
    assert r["stamps"]["result"] - r["stamps"]["cancel"] < 20.0
    assert out["after"]["success"], out["after"]


def test_cancel_while_executing_returns_the_robot_to_teleop_standing(actions):
    """Cancelled a quarter into the motion: the stream stops, the mode goes back to teleop, the task is
    reported not done (measured in the simulator), and the robot stands: no fall, base upright."""
    from roloma_planner.model.robot import load_robot
    from roloma_planner.ros import names
    from roloma_planner.ros.bag import read_messages

    bag, out = actions
    r = out["motion"]
    assert r["cancelled"] and not r["success"] and "cancelled while executing" in r["reason"], r
    o = r["outcome"]
    assert o is not None and not o["done"] and not o["fell"], o
    T = names.topics()
    modes = [m.data for _, _, m in read_messages(bag, [T.mode])]
    assert modes[-1] == "teleop", modes
    odom = [m for _, _, m in read_messages(bag, [T.odom])]
    p, q = odom[-1].pose.pose.position, odom[-1].pose.pose.orientation
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, 1 - 2 * (q.x ** 2 + q.y ** 2)))))
    z0 = float(load_robot().q_standing[2])
    print(f"after the cancel: base z {p.z:.3f} m (standing {z0:.3f}), tilt {tilt:.1f} deg")
    assert p.z > 0.85 * z0 and tilt < 10.0
    v = odom[-1].twist.twist.linear
    assert np.linalg.norm([v.x, v.y, v.z]) < 0.1          # at rest


def test_the_planner_answers_from_its_library(actions):
    """With planner.library set at runtime, a request is answered from the library's nearest entry: served when the
    robot stands where the entry started, else solved (cold: config/library.yaml's default); the result says which,
    and it is a plan."""
    _, out = actions
    r, plain = out["library"], out["after"]
    print(f"library goal: source {r['source']}, solve time {r['solve_time_s']:.3f} s")
    assert plain["source"] == "solve", plain
    assert r["success"] and r["source"] in ("library", "cold solve"), r
    assert r["trajectory_id"] and r["duration"] > 0 and r["suf_exact_mean"] > 0
