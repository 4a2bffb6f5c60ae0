"""Real-time factor of the MuJoCo simulator with the 400 Hz joint controller (headless, no ROS).

    roloma bench sim [--json] [--duration S] [--physics-hz HZ] [--control-hz HZ]

Cases: `stand` (autonomous stand, the controller alone), `trajectory` (a synthetic whole-body
motion streamed as 400 Hz references, arm moving, with the wheel prop), `teleop` (the trot gait walking
forward: gait IK + feed-forward on top of the controller). Goal: >= 5x real time at 1 kHz physics.
"""
from __future__ import annotations

import math
import time

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, UsageError, description, positive_float


def _synthetic_trajectory(robot, duration: float):
    """Arm joints swinging around the standing pose (no planner needed): a Trajectory."""
    import numpy as np

    from roloma_planner.trajectory import Trajectory
    from roloma_sim.control.controller import StandFeedforward

    rate = 50.0
    n = int(duration * rate) + 1
    t = np.arange(n) / rate
    q = np.tile(robot.q_standing, (n, 1))
    arm = np.array(robot.arm_joint_indices) + 7
    q[:, arm[0]] += 0.3 * np.sin(2 * math.pi * 0.25 * t)
    q[:, arm[2]] += 0.2 * np.sin(2 * math.pi * 0.25 * t)
    v = np.zeros((n, robot.nv))
    v[1:, 6:] = np.diff(q[:, 7:], axis=0) * rate
    ff = StandFeedforward(robot)
    tau = np.array([ff(q[k, 7:]) for k in range(n - 1)])
    return Trajectory(t, q, v, tau, np.zeros((n - 1, 4, 3)), np.ones((n - 1, 4), bool), {"task": "bench"})


CASES = ("stand", "trajectory", "teleop")   # --cases: standing still, a streamed trajectory, teleop walking


def _run(case: str, duration: float, physics_hz: float, control_hz: float) -> dict:
    from roloma_planner.model.robot import load_robot
    from roloma_sim.execute import TrajectoryStreamer
    from roloma_sim.simulator import Simulator

    robot = load_robot()
    t0 = time.perf_counter()
    if case == "teleop":
        sim = Simulator(robot, task=None, mode="teleop", physics_rate_hz=physics_hz, control_rate_hz=control_hz)
        sim.run(1.0)                     # into the walking stance
        sim.set_command(0.2, 0.0, 0.0)
    elif case == "trajectory":
        sim = Simulator(robot, task="turn_wheel", mode="autonomous", physics_rate_hz=physics_hz,
                        control_rate_hz=control_hz)
        sim.pre_tick_hooks.append(TrajectoryStreamer(_synthetic_trajectory(robot, duration), sim))
    else:                                # "stand"
        sim = Simulator(robot, task="turn_wheel", mode="autonomous", physics_rate_hz=physics_hz,
                        control_rate_hz=control_hz)
    build = time.perf_counter() - t0
    sim_t0, ticks0 = sim.t, sim.ticks
    wall = sim.run(duration)
    # the same model stepped bare (no controller, torques held): the physics alone, for comparison
    import mujoco

    d = mujoco.MjData(sim.model)
    mujoco.mj_copyData(d, sim.model, sim.data)
    n_bare = int(min(duration, 2.0) * physics_hz)
    tb = time.perf_counter()
    for _ in range(n_bare):
        mujoco.mj_step(sim.model, d)
    bare = (time.perf_counter() - tb) / n_bare
    return {"case": case, "physics_hz": physics_hz, "control_hz": control_hz, "sim_s": sim.t - sim_t0,
            "wall_s": wall, "real_time_factor": (sim.t - sim_t0) / wall, "build_s": build,
            "control_ticks": sim.ticks - ticks0, "fell": sim.fell,
            "us_per_physics_step": 1e6 * wall / max(1, round((sim.t - sim_t0) * physics_hz)),
            "us_per_bare_mj_step": 1e6 * bare, "physics_only_real_time_factor": 1.0 / (bare * physics_hz)}


def main(argv: list[str] | None = None) -> int:
    p = ArgumentParser(prog="roloma bench sim", description=description(__doc__))
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.add_argument("--duration", type=positive_float, default=10.0, help="[s] simulated per case (default 10)")
    p.add_argument("--physics-hz", type=positive_float, default=1000.0)
    p.add_argument("--control-hz", type=positive_float, default=400.0)
    p.add_argument("--cases", default=",".join(CASES), help=f"comma-separated subset of {', '.join(CASES)}")
    a = p.parse_args(argv)
    unknown = [c.strip() for c in a.cases.split(",") if c.strip() and c.strip() not in CASES]
    if unknown:
        raise UsageError(f"--cases: unknown case(s) {', '.join(unknown)} (available: {', '.join(CASES)})")
    results = [_run(c.strip(), a.duration, a.physics_hz, a.control_hz) for c in a.cases.split(",") if c.strip()]
    goal = 5.0
    out = {"benchmark": "sim", "goal_real_time_factor": goal, "cases": results,
           "real_time_factor": results[0]["real_time_factor"] if results else None,
           "meets_goal": all(r["real_time_factor"] >= goal for r in results)}
    if a.json:
        emit(out)
    else:
        for r in results:
            print(f"[bench sim] {r['case']:<10} {r['physics_hz']:.0f} Hz physics, {r['control_hz']:.0f} Hz control: "
                  f"{r['sim_s']:.1f} s in {r['wall_s']:.2f} s = x{r['real_time_factor']:.1f} real time "
                  f"({r['us_per_physics_step']:.0f} us per physics step incl. control; bare mj_step "
                  f"{r['us_per_bare_mj_step']:.0f} us = x{r['physics_only_real_time_factor']:.1f})"
                  f"{' FELL' if r['fell'] else ''}")
        print(f"[bench sim] goal x{goal:.0f}: {'met' if out['meets_goal'] else 'NOT met'}")
    return 0
