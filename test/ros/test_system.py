"""Headless, bag-recorded launch test of the whole system: `roloma launch --headless --record`, the
operator calls turn_wheel (robust) and pull_lever (baseline), sends bad inputs, then every assertion is
made on the MCAP recording alone. The whole flow runs twice: with the simulator at 1x real time and
forced to 0.3x (`--sim-rtf 0.3`, a slow host on purpose). Both must show the same: the wheel turned,
the lever pulled, every grasp made, no fall. Whether the robot succeeds never depends on the host
keeping real time."""
import json
import math
import os
import signal
import time

import numpy as np
import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]
RATE = 25.0          # planning rate [Hz] for the test (the default is 50 Hz)


SIM_RTFS = [1.0, 0.3]


@pytest.fixture(scope="module", params=SIM_RTFS, ids=lambda r: f"sim{r:g}x")
def system(tmp_path_factory, request):
    """The launched stack at the simulator pace `request.param`; yields (bag path, call results, launcher
    output); stops everything at the end."""
    import threading

    from roloma_planner.ros.client import call_task
    from test.conftest import DOMAIN_ID
    from test.ros.launched import launched_system, stop

    bag = tmp_path_factory.mktemp("system") / "bag"
    with launched_system(bag, "--sim-rtf", str(request.param)) as launcher:
        results = {}
        results["rtf"] = request.param
        results["turn_wheel"] = call_task("turn_wheel", objective="robust", rate_hz=RATE, wait=True, timeout=600,
                                          domain=DOMAIN_ID)
        # a second request while the lever plans or runs is refused; the first one is unaffected
        # the lever through the operator's command line: `roloma call --wait` prints what the robot did
        th = threading.Thread(target=lambda: results.__setitem__("pull_lever", _cli_call("pull_lever")))
        with PlannerStateWatch(DOMAIN_ID) as watch:      # subscribed (and matched) before the request goes out
            th.start()
            # (accepted at once; on a busy host at 0.3x the CLI's start-up and the wait for rest take a while)
            assert watch.wait_for(("preparing", "planning", "executing"), 180), \
                ("the lever request never started", watch.seen)
            results["busy"] = call_task("turn_wheel", rate_hz=RATE, domain=DOMAIN_ID)
        th.join(700)
        results["bad"] = _bad_inputs(call_task, DOMAIN_ID)
        stop(launcher)
        yield bag, results, launcher.lines


def _cli_call(task: str) -> dict:
    """`roloma call TASK --wait`: its JSON answer, plus its exit code and last stderr line."""
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "call", task, "--rate-hz", str(RATE), "--wait",
                        "--timeout", "600"], capture_output=True, text=True, timeout=700)
    res = json.loads(p.stdout.strip().splitlines()[-1])
    res.update(exit_code=p.returncode, said=(p.stderr.strip().splitlines() or [""])[-1])
    return res


class PlannerStateWatch:
    """Every state on the planner's latched status topic, from a subscription of its own."""

    def __init__(self, domain: int):
        self.domain = domain
        self.seen: list[str] = []

    def __enter__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import DurabilityPolicy, QoSProfile
        from std_msgs.msg import String

        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=self.domain)
        self.node = rclpy.create_node("status_watch", context=self.ctx)
        self.node.create_subscription(String, "/roloma/planner/status",
                                      lambda m: self.seen.append(json.loads(m.data)["state"]),
                                      QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        assert self.wait_for(("idle",), 30), "no planner status (latched) received"
        return self

    def wait_for(self, states, timeout: float) -> bool:
        """True once any state in `states` has been seen (now or earlier)."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(s in states for s in self.seen):
                return True
            self.ex.spin_once(timeout_sec=0.05)
        return any(s in states for s in self.seen)

    def __exit__(self, *exc):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def _bad_inputs(call_task, domain):
    from roloma_planner.requests import Pose

    out = {}
    out["nan"] = call_task("turn_wheel", Pose([math.nan, 0.0, 0.7]), rate_hz=RATE, domain=domain)
    out["quaternion"] = call_task("turn_wheel", Pose([0.95, 0, 0.72], [0, 0, 0, 2.0]), rate_hz=RATE, domain=domain)
    out["unreachable"] = call_task("turn_wheel", Pose([3.0, 0, 0.7], [0.5, -0.5, -0.5, 0.5]), rate_hz=RATE,
                                   domain=domain)
    out["bad_param"] = call_task("pull_lever", params={"length": 9.0}, rate_hz=RATE, domain=domain)
    out["unknown_param"] = call_task("pull_lever", params={"colour": "red"}, rate_hz=RATE, domain=domain)
    # a wheel facing away from the robot: reachable, but the gripper cannot point into it
    out["solver"] = call_task("turn_wheel", Pose([0.95, 0.0, 0.72], [-0.5, 0.5, -0.5, 0.5]), rate_hz=RATE,
                              params={"solver_options": {"max_iter": 15}}, domain=domain)
    return out


def _msgs(bag, topics):
    from roloma_planner.ros.bag import read_messages

    return list(read_messages(bag, topics))


def test_tasks_done_as_measured_in_the_simulator(system):
    """The operator's answer (`call --wait`) is what the robot did: done, with the measured prop motion."""
    bag, results, lines = system
    for task in ("turn_wheel", "pull_lever"):
        r = results[task]
        assert r["success"], (task, r)
        o = r["outcome"]
        print(f"[{task} at {results['rtf']}x] {o}")
        assert r["executed"] and o["done"], (task, o)
        assert o["outcome"] == "completed" and not o["fell"] and o["grasped"] == o["prop"]
        assert o["late_samples"] == 0 and o["missing_samples"] == 0, o
        assert r["suf_min"] > 0 and r["suf_mean"] >= r["suf_min"]
    lever = results["pull_lever"]                     # via `roloma call --wait`
    assert lever["exit_code"] == 0 and lever["said"] == "pull_lever: done", lever


def test_reference_stream_in_sim_time(system):
    """400 samples per simulated second, every one once and in order, each at the recorder ahead of its
    time on the recorded sim clock."""
    from roloma_planner.ros.replay import sim_pace, stream_timing

    bag, results, lines = system
    refs = [m for _, _, m in _msgs(bag, ["/roloma/reference"])]
    timings, stamps, _ = stream_timing(bag)
    assert len(timings) == 2
    for tid, timing in timings.items():
        ms = [m for m in refs if m.trajectory_id == tid]
        assert [m.index for m in ms] == list(range(ms[0].count))          # every sample, in order
        print(f"[stream {tid} at {results['rtf']}x] {timing}")
        assert timing["rate_per_sim_s"] == pytest.approx(400.0, rel=1e-6)
        assert timing["lead_min_s"] > 0.0 and timing["late_at_recorder"] == 0, timing
    pace = sim_pace(bag)
    print(f"[sim pace at target {results['rtf']}x] {pace}")
    assert pace["overall"] <= results["rtf"] * 1.05           # the pacing holds the target (and no more)
    if results["rtf"] < 1.0:
        # the slow setting was what held it: in some 10 s window it ran at the target (overall it can be lower,
        # on a host that cannot keep even 0.3x while the planner solves; the CI machine ran 0.22x overall)
        assert pace["window_max"] >= results["rtf"] * 0.8, pace


def test_wheel_and_lever_moved_grasps_no_fall_from_the_recording(system):
    """Read from the recording alone: prop angles against the recorded plans, grasp events, falls, modes."""
    from roloma_msgs_py.convert import trajectory_from_msg
    from roloma_planner.execution import ExecutionSpec

    bag, results, _ = system
    modes = [m.data for _, _, m in _msgs(bag, ["/roloma/mode"])]
    compact = [m for i, m in enumerate(modes) if i == 0 or m != modes[i - 1]]
    assert compact == ["teleop", "autonomous", "teleop", "autonomous", "teleop"], compact
    props = [(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, dict(zip(m.name, m.position)))
             for _, _, m in _msgs(bag, ["/roloma/prop_joints"])]
    plans = {m.trajectory_id: trajectory_from_msg(m) for _, _, m in _msgs(bag, ["/roloma/planned_whole_body"])}
    for task in ("turn_wheel", "pull_lever"):
        spec = ExecutionSpec.from_meta(plans[results[task]["trajectory_id"]].meta)
        angle = np.array([p[spec.prop_joint] for _, p in props])
        d = angle - angle[0]
        moved = d[np.argmax(d * np.sign(spec.expected_prop_motion_rad))]      # the furthest along the plan
        print(f"[{task} at {results['rtf']}x] {spec.prop_joint} moved {np.degrees(moved):.1f} deg of "
              f"{np.degrees(spec.expected_prop_motion_rad):.1f}")
        if task == "turn_wheel":
            assert np.degrees(abs(moved)) >= 330.0
        else:
            assert moved / spec.expected_prop_motion_rad >= 0.95
    events = [m.data for _, _, m in _msgs(bag, ["/roloma/sim/events"])]
    grasped = [e for e in events if e.startswith("grasped")]
    assert [g.split()[1] for g in grasped] == ["wheel_grasp", "lever_grasp"], grasped
    status = [json.loads(m.data) for _, _, m in _msgs(bag, ["/roloma/sim/status"])]
    assert status and not any(s.get("fell") for s in status)
    assert all(s["controller"]["late"] == 0 for s in status)
    recorded = {json.loads(m.data)["trajectory_id"]: json.loads(m.data) for _, _, m in _msgs(bag, ["/roloma/task_outcome"])}
    assert all(recorded[results[t]["trajectory_id"]]["done"] for t in ("turn_wheel", "pull_lever"))
    sufs = [m for _, _, m in _msgs(bag, ["/roloma/suf"])]
    assert len(sufs) >= 2 and all(len(m.suf) == len(m.time) > 10 for m in sufs)


def test_bad_inputs_fail_with_reason_and_nothing_moves(system):
    bag, results, lines = system
    bad = results["bad"]
    assert not bad["nan"]["success"] and "NaN" in bad["nan"]["reason"]
    assert not bad["quaternion"]["success"] and "unit" in bad["quaternion"]["reason"]
    assert not bad["unreachable"]["success"] and "reach" in bad["unreachable"]["reason"]
    assert not bad["bad_param"]["success"] and "length" in bad["bad_param"]["reason"]
    assert not bad["unknown_param"]["success"] and "unknown parameter" in bad["unknown_param"]["reason"]
    assert not bad["solver"]["success"] and "did not converge" in bad["solver"]["reason"]
    assert not results["busy"]["success"] and "busy" in results["busy"]["reason"]
    # the nodes kept running: the launcher stopped them cleanly at the end, not a crash
    assert not any("exited with" in l for l in lines), [l for l in lines if "exited with" in l]
    # nothing executed from the failed requests: exactly the two good trajectories were streamed
    ids = {m.trajectory_id for _, _, m in _msgs(bag, ["/roloma/reference"])}
    assert len(ids) == 2


def test_replay_reproduces_the_recorded_references(system, processes, tmp_path):
    """`roloma replay --topics /roloma/reference` republishes exactly what was recorded."""
    bag, _, _ = system
    out = tmp_path / "replayed"
    rec = processes.start_python("recorder2", "roloma_planner.ros.nodes.recorder", str(out))
    assert processes.wait_for_line(rec, "recording to", 30)
    import sys

    rep = processes.start("replay", [sys.executable, "-m", "roloma_planner.cli.main", "replay", str(bag),
                                      "--topics", "/roloma/reference", "--speed", "4"])
    assert rep.popen.wait(120) == 0, rep.lines
    time.sleep(1.0)
    os.killpg(rec.popen.pid, signal.SIGINT)
    assert rec.popen.wait(20) == 0
    orig = [m for _, _, m in _msgs(bag, ["/roloma/reference"])]
    again = [m for _, _, m in _msgs(out, ["/roloma/reference"])]
    assert len(again) == len(orig)
    for a, b in zip(orig, again):
        assert (a.trajectory_id, a.index) == (b.trajectory_id, b.index)
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.effort, b.effort)


def test_replay_analyze_report_from_the_recording(system, tmp_path):
    """`roloma replay LOG --analyze`: tracking error, recomputed SUF, the paper's and the exact (equal to the recorded
    profiles: the robust wheel's exact one is the planner's exact floor's measurement), the
    stream's lead over the sim clock and the simulator's pace, from the recording alone, into a PNG."""
    from roloma_planner.ros.replay import analyze

    bag, results, _ = system
    report = analyze(bag, tmp_path / "report.png")
    assert (tmp_path / "report.png").stat().st_size > 10_000
    ids = {results[t]["trajectory_id"] for t in ("turn_wheel", "pull_lever")}
    assert {e["trajectory_id"] for e in report["trajectories"]} == ids
    for e in report["trajectories"]:
        assert e["recorded_suf_max_diff"] < 1e-6 and e["suf_min"] > 0
        assert e["recorded_suf_exact_max_diff"] < 1e-4 and e["suf_exact_min"] > 0
    assert set(report["stream_timing"]) == ids
    assert all(t["samples"] == 1601 and t["lead_min_s"] > 0 for t in report["stream_timing"].values())
    assert report["sim_real_time_factor"]["overall"] > 0
    # the reference in force against the measured joints, matched in sim time: computed and sane
    assert 0.0 < report["tracking_error_max_rad"] < 1.0, report["tracking_error_max_rad"]


def test_replay_renders_the_recorded_motion(system, tmp_path):
    """`roloma replay LOG --render`: the executed motions drawn from the recording alone (robot and the
    wheel at its recorded angle, no simulator): a video whose frames change as the robot moves."""
    import imageio.v2 as iio2

    from roloma_planner.ros.replay import render

    bag, _, _ = system
    out = render(bag, tmp_path / "motion.mp4", fps=2.0)
    frames = [np.asarray(f, dtype=float) for f in iio2.mimread(out, memtest=False)]
    assert len(frames) >= 10
    assert np.abs(frames[-1] - frames[0]).mean() > 1.0        # the robot moved in the picture
