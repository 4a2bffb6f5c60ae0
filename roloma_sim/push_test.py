"""Push tests: the largest slowly increasing force the robot survives at a body, per direction.

For a held pose (the robot standing under the joint controller, arm up by default) or during a planned
trajectory (streamed through the same controller as `roloma sim-run`), a force ramping up at `rate`
[N/s] from zero is applied at a point of a body (default: the end effector) through
`data.xfrc_applied` with the moment correction `(p - xipos) x F` (`Simulator.set_push`). A trial ends
at the first failure:
- `slip`:   a foot slides more than `slip_threshold` (1 cm) on the ground (contact-point sliding, not
            rolling, integrated from the push start);
- `lift`:   a foot loses contact for more than `lift_time` (20 ms) or rises more than 1 cm;
- `tilt`:   the base tilts more than `tilt_threshold_deg` (10°) from its tilt at the push start;
- `ee`:     the end effector deviates more than `ee_threshold` from where it is without the push (held:
            its position at the push start; trajectory: an unpushed run at the same time);
or at `max_force` / the end of the trajectory (`none`). The force of the last control tick before the
failure is the survived force. Each direction restarts from the same snapshot (deterministic).
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from roloma_sim.control.modes import AUTONOMOUS
from roloma_sim.control.loop import tilt_of
from roloma_sim.execute import TrajectoryStreamer
from roloma_sim.simulator import Simulator


@dataclass
class PushResult:
    direction: list[float]
    azimuth_deg: float
    elevation_deg: float
    survived_n: float           # largest force magnitude survived [N]
    failure: str                # slip | lift | tilt | ee | none
    failure_time_s: float | None
    detail: str


def push_directions(n: int = 8, vertical: bool = False) -> list[np.ndarray]:
    """`n` horizontal unit vectors (azimuth 0 = +x, world) plus up and down if `vertical`."""
    dirs = [np.array([math.cos(2 * math.pi * k / n), math.sin(2 * math.pi * k / n), 0.0]) for k in range(n)]
    if vertical:
        dirs += [np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, -1.0])]
    return dirs


def _resolve_frame(sim: Simulator, frame: str | None) -> str:
    import mujoco

    name = frame or sim.robot.ee_frame
    if mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0:
        return name
    if mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, name) >= 0:
        return name
    pm = sim.robot.model
    if pm.existFrame(name):          # a Pinocchio frame without a site: push at its joint's body
        from roloma_sim.model import body_name

        return body_name(pm, pm.frames[pm.getFrameId(name)].parentJoint)
    raise ValueError(f"push-test: no site, body or frame called '{name}'")


def _point_of(sim: Simulator, target: str) -> np.ndarray:
    import mujoco

    sid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_SITE, target)
    if sid >= 0:
        return sim.data.site_xpos[sid].copy()
    bid = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, target)
    return sim.data.xpos[bid].copy()


def run_push_test(trajectory=None, *, frame: str | None = None, directions: int = 8, vertical: bool = False,
                  rate: float = 25.0, max_force: float = 400.0, slip_threshold: float = 0.01,
                  lift_time: float = 0.02, tilt_threshold_deg: float = 10.0, ee_threshold: float = 0.10,
                  push_start: float | None = None, settle: float = 0.5, pose: str = "standing",
                  robot=None) -> dict:
    """Push test for a held pose (`trajectory` None; `pose` standing = arm up, or parked) or during a
    `Trajectory` (the ramp starts at `push_start` [s], default the task phase start). Returns a dict with
    `results` (one PushResult dict per direction), `worst` and the settings."""
    if robot is None:
        from roloma_planner.model.robot import load_robot

        robot = load_robot()
    if trajectory is not None:
        q0 = trajectory.q[0]
    else:
        q0 = robot.q_standing.copy()
        if pose == "parked":
            q0[7:] = robot.q_arm_parked
        elif pose != "standing":
            raise ValueError("pose must be 'standing' or 'parked'")
    sim = Simulator(robot, task=None, placements=[], q0=q0, mode=AUTONOMOUS)
    sim.modes.complete_after = None          # keep the trajectory's end pose; no switch to teleop
    target = _resolve_frame(sim, frame)
    streamer = None
    nominal_ee: dict[int, np.ndarray] = {}
    if trajectory is None:
        sim.run(settle)
        t_push, t_stop = sim.t, math.inf
    else:
        streamer = TrajectoryStreamer(trajectory, sim)
        sim.pre_tick_hooks.append(streamer)
        tp = trajectory.meta.get("task_params") or {}
        t_push = streamer.t_start + (float(tp.get("reach_time", 0.0)) if push_start is None else float(push_start))
        t_stop = streamer.t_start + trajectory.duration + 0.25
        sim.run(max(0.0, t_push - sim.t))

        def record(s: Simulator) -> None:
            nominal_ee[s.ticks] = _point_of(s, sim.robot.ee_frame)

        sim.tick_hooks.append(record)
        snap = sim.snapshot()
        last = streamer.last
        sim.run(t_stop - sim.t)                # the unpushed reference run
        sim.tick_hooks.remove(record)
        sim.restore(snap)
        streamer.last = last
    snap = sim.snapshot()
    stream_last = streamer.last if streamer is not None else None
    ee0 = _point_of(sim, sim.robot.ee_frame)
    tilt0 = sim.base_tilt()
    feet0 = sim.foot_positions()
    results: list[PushResult] = []
    for d in push_directions(directions, vertical):
        sim.restore(snap)
        if streamer is not None:
            streamer.last = stream_last
        sim.mark_feet()
        state = {"fail": None, "survived": 0.0, "t": None, "detail": "", "off": np.zeros(4)}
        t0 = sim.t
        prev_dt = sim.control_dt

        def check(s: Simulator) -> None:
            if state["fail"] is not None:
                return
            F = rate * (s.t - t0)
            q = s.q_measured
            contact = s.feet_in_contact()
            state["off"] = np.where(contact, 0.0, state["off"] + prev_dt)
            feet = s.foot_positions()
            if s.foot_slip() > slip_threshold:
                state.update(fail="slip", detail=f"foot slid {s.foot_slip() * 100:.1f} cm")
            elif np.max(state["off"]) > lift_time or np.max(feet[:, 2] - feet0[:, 2]) > 0.01:
                i = int(np.argmax(np.maximum(state["off"], feet[:, 2] - feet0[:, 2])))
                state.update(fail="lift", detail=f"{s.robot.legs[i]} foot lifted")
            elif math.degrees(abs(tilt_of(q) - tilt0)) > tilt_threshold_deg:
                state.update(fail="tilt", detail=f"base tilted {math.degrees(tilt_of(q)):.1f} deg")
            else:
                ref = ee0 if streamer is None else nominal_ee.get(s.ticks, None)
                if ref is not None:
                    dev = float(np.linalg.norm(_point_of(s, s.robot.ee_frame) - ref))
                    if dev > ee_threshold:
                        state.update(fail="ee", detail=f"end effector {dev * 100:.1f} cm off")
            if state["fail"] is None:
                state["survived"] = F
            else:
                state["t"] = s.t - t0
            s.set_push(target, min(F + rate * s.control_dt, max_force) * d)

        sim.tick_hooks.append(check)
        sim.set_push(target, 0.0 * d)
        t_end = min(t0 + max_force / rate + 0.05, t_stop)
        sim.run(t_end - sim.t, until=lambda s: state["fail"] is not None)
        sim.tick_hooks.remove(check)
        sim.set_push(None, None)
        az = math.degrees(math.atan2(d[1], d[0]))
        el = math.degrees(math.asin(max(-1.0, min(1.0, d[2]))))
        results.append(PushResult([float(x) for x in d], round(az, 1), round(el, 1), round(float(state["survived"]), 2),
                                  state["fail"] or "none", state["t"],
                                  state["detail"] or ("reached max force" if t_end < t_stop else "trajectory ended")))
    worst = min(results, key=lambda r: r.survived_n)
    return {"mode": "trajectory" if trajectory is not None else f"held ({pose})",
            "trajectory_task": trajectory.meta.get("task") if trajectory is not None else None,
            "frame": target, "rate_n_per_s": rate, "max_force_n": max_force,
            "thresholds": {"slip_m": slip_threshold, "lift_s": lift_time, "tilt_deg": tilt_threshold_deg,
                           "ee_m": ee_threshold},
            "results": [asdict(r) for r in results], "worst": asdict(worst),
            "worst_force_n": worst.survived_n}


def format_table(report: dict) -> str:
    lines = [f"push test: {report['mode']}, force at '{report['frame']}', ramp {report['rate_n_per_s']:g} N/s",
             f"{'azimuth':>8} {'elev':>6} {'survived [N]':>13}  failure  detail"]
    for r in report["results"]:
        lines.append(f"{r['azimuth_deg']:8.1f} {r['elevation_deg']:6.1f} {r['survived_n']:13.1f}  "
                     f"{r['failure']:<7}  {r['detail']}")
    w = report["worst"]
    lines.append(f"worst: {w['survived_n']:.1f} N towards azimuth {w['azimuth_deg']:.0f} deg, "
                 f"elevation {w['elevation_deg']:.0f} deg ({w['failure']})")
    return "\n".join(lines)
