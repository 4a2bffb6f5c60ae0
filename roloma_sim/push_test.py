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
- `saturation`: some joint's commanded torque has been at its limit for more than `saturation_time`
            (None: not a failure);
- `ee`:     the end effector deviates more than `ee_threshold` from where it is without the push (held:
            its position at the push start; trajectory: an unpushed run at the same time). None: not a
            failure, only reported (`ee_deviation_m`: it measures the PD gains' stiffness, not balance);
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
    failure: str                # slip | lift | tilt | saturation | ee | none
    failure_time_s: float | None
    detail: str
    ee_deviation_m: float = 0.0  # largest end-effector deviation before the failure [m]


def push_directions(n: int = 8, vertical: bool = False) -> list[np.ndarray]:
    """`n` horizontal unit vectors (azimuth 0 = +x, world) plus up and down if `vertical`."""
    if n < 1:
        raise ValueError("push-test: directions must be >= 1")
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


def run_push_test(trajectory=None, *, frame: str | None = None, directions: int | list = 8, vertical: bool = False,
                  rate: float = 25.0, max_force: float = 400.0, slip_threshold: float = 0.01,
                  lift_time: float = 0.02, tilt_threshold_deg: float = 10.0, ee_threshold: float | None = 0.10,
                  saturation_time: float | None = None, push_start: float | None = None, hold_after: float = 0.25,
                  settle: float = 0.5, pose: str = "standing", robot=None, progress=None) -> dict:
    """Push test for a held pose (`trajectory` None; `pose` standing = arm up, or parked) or during a
    `Trajectory` (the ramp starts at `push_start` [s] after its start, default the task phase start; a push
    start at or after its duration pushes the held final pose, for up to `hold_after` [s] past the end, the final
    knot streamed as a hold: `Trajectory.with_hold`).
    directions: a count (`push_directions`) or a list of unit vectors (world). Returns a dict with `results`
    (one PushResult dict per direction), `worst` and the settings. progress(done, total, result): after each
    direction (e.g. a progress bar)."""
    if robot is None:
        from roloma_planner.model.robot import load_robot

        robot = load_robot()
    q0 = _initial_q(robot, trajectory, pose)
    sim = Simulator(robot, task=None, placements=[], q0=q0, mode=AUTONOMOUS)
    sim.modes.complete_after = None          # keep the trajectory's end pose; no switch to teleop
    target = _resolve_frame(sim, frame)
    streamer, t_stop, nominal_ee = _advance_to_push(sim, trajectory, push_start, settle, hold_after)
    snap = sim.snapshot()
    stream_last = streamer.last if streamer is not None else None
    crit = _Criteria(slip_threshold, lift_time, tilt_threshold_deg, ee_threshold, saturation_time,
                     ee0=_point_of(sim, sim.robot.ee_frame), tilt0=sim.base_tilt(), feet0=sim.foot_positions(),
                     nominal_ee=nominal_ee if streamer is not None else None)
    results: list[PushResult] = []
    if isinstance(directions, int):
        dirs = push_directions(directions, vertical)
    else:
        dirs = [np.asarray(d, dtype=float) / np.linalg.norm(d) for d in directions]
    for d in dirs:
        sim.restore(snap)
        if streamer is not None:
            streamer.last = stream_last
        results.append(_push_direction(sim, d, target, rate, max_force, t_stop, crit))
        if progress is not None:
            progress(len(results), len(dirs), results[-1])
    worst = min(results, key=lambda r: r.survived_n)
    return {"mode": "trajectory" if trajectory is not None else f"held ({pose})",
            "trajectory_task": trajectory.meta.get("task") if trajectory is not None else None,
            "frame": target, "rate_n_per_s": rate, "max_force_n": max_force,
            "thresholds": {"slip_m": slip_threshold, "lift_s": lift_time, "tilt_deg": tilt_threshold_deg,
                           "ee_m": ee_threshold, "saturation_s": saturation_time},
            "results": [asdict(r) for r in results], "worst": asdict(worst),
            "worst_force_n": worst.survived_n}


def _initial_q(robot, trajectory, pose: str) -> np.ndarray:
    """The start configuration: the trajectory's first knot, else the standing pose (arm parked if
    `pose` is 'parked')."""
    if trajectory is not None:
        return trajectory.q[0]
    q0 = robot.q_standing.copy()
    if pose == "parked":
        q0[7:] = robot.q_arm_parked
    elif pose != "standing":
        raise ValueError("pose must be 'standing' or 'parked'")
    return q0


def _advance_to_push(sim: Simulator, trajectory, push_start: float | None, settle: float,
                     hold_after: float) -> tuple[TrajectoryStreamer | None, float, dict[int, np.ndarray]]:
    """Run `sim` up to the push start: `settle` [s] for a held pose, else stream `trajectory` up to
    `push_start` [s] after its start (default its `reach_time`) and record an unpushed reference run of
    the end effector to the end (+`hold_after` s holding the last knot), then rewind. Returns (streamer or None,
    stop time [s] (inf when held), end-effector position [m, world] per control tick of the reference run)."""
    nominal_ee: dict[int, np.ndarray] = {}
    if trajectory is None:
        sim.run(settle)
        return None, math.inf, nominal_ee
    # the robot keeps the final pose after the motion (a stream that ends would blend it to the safe stand)
    streamer = TrajectoryStreamer(trajectory.with_hold(hold_after + sim.control_dt), sim)
    sim.pre_tick_hooks.append(streamer)
    tp = trajectory.meta.get("task_params") or {}
    t_push = streamer.t_start + (float(tp.get("reach_time", 0.0)) if push_start is None else float(push_start))
    t_stop = streamer.t_start + trajectory.duration + hold_after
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
    return streamer, t_stop, nominal_ee


@dataclass
class _Criteria:
    """Failure thresholds and the state at the push start they are measured from (world frame)."""

    slip_threshold: float           # [m] foot sliding
    lift_time: float                # [s] a foot out of contact
    tilt_threshold_deg: float       # [deg] base tilt change
    ee_threshold: float | None      # [m] end-effector deviation (None: reported, not a failure)
    saturation_time: float | None   # [s] a joint torque at its limit (None: not a failure)
    ee0: np.ndarray                 # end effector at the push start [m]
    tilt0: float                    # base tilt at the push start [rad]
    feet0: np.ndarray               # feet at the push start [m], one row per foot
    nominal_ee: dict[int, np.ndarray] | None   # trajectory: unpushed end effector per tick; held: None


class _RampCheck:
    """Tick hook of one direction: checks the failures, keeps the force survived and sets the next push,
    F = rate * (t - t0) [N] along unit `d` (world), capped at `max_force`, at `target`."""

    def __init__(self, sim: Simulator, d: np.ndarray, target: str, rate: float, max_force: float,
                 crit: _Criteria):
        self.d, self.target, self.rate, self.max_force, self.crit = d, target, rate, max_force, crit
        self.fail: str | None = None
        self.survived = 0.0
        self.t: float | None = None
        self.detail = ""
        self.off = np.zeros(4)       # time [s] each foot has been out of contact
        self.saturated = np.zeros(sim.robot.nj)   # time [s] each joint's torque has been at its limit
        self.ee_dev = 0.0
        self.t0 = sim.t
        self.prev_dt = sim.control_dt

    def __call__(self, s: Simulator) -> None:
        if self.fail is not None:
            return
        F = self.rate * (s.t - self.t0)
        failure = self._failure(s)
        if failure is None:
            self.survived = F
        else:
            self.fail, self.detail = failure
            self.t = s.t - self.t0
        s.set_push(self.target, min(F + self.rate * s.control_dt, self.max_force) * self.d)

    def _failure(self, s: Simulator) -> tuple[str, str] | None:
        """(failure, detail) of the first criterion violated at this tick, or None."""
        c = self.crit
        q = s.q_measured
        contact = s.feet_in_contact()
        self.off = np.where(contact, 0.0, self.off + self.prev_dt)
        feet = s.foot_positions()
        if s.foot_slip() > c.slip_threshold:
            return "slip", f"foot slid {s.foot_slip() * 100:.1f} cm"
        if np.max(self.off) > c.lift_time or np.max(feet[:, 2] - c.feet0[:, 2]) > 0.01:
            i = int(np.argmax(np.maximum(self.off, feet[:, 2] - c.feet0[:, 2])))
            return "lift", f"{s.robot.legs[i]} foot lifted"
        if math.degrees(abs(tilt_of(q) - c.tilt0)) > c.tilt_threshold_deg:
            return "tilt", f"base tilted {math.degrees(tilt_of(q)):.1f} deg"
        self.saturated = np.where(s.controller.at_limit, self.saturated + self.prev_dt, 0.0)
        if c.saturation_time is not None and np.max(self.saturated) > c.saturation_time:
            j = int(np.argmax(self.saturated))
            return "saturation", f"{s.robot.joint_names[j]} at its torque limit for {self.saturated[j]:.2f} s"
        ref = c.ee0 if c.nominal_ee is None else c.nominal_ee.get(s.ticks, None)
        if ref is not None:
            dev = float(np.linalg.norm(_point_of(s, s.robot.ee_frame) - ref))
            self.ee_dev = max(self.ee_dev, dev)
            if c.ee_threshold is not None and dev > c.ee_threshold:
                return "ee", f"end effector {dev * 100:.1f} cm off"
        return None


def _push_direction(sim: Simulator, d: np.ndarray, target: str, rate: float, max_force: float,
                    t_stop: float, crit: _Criteria) -> PushResult:
    """One trial from the current state: ramp the push along `d` until a failure, `max_force` [N] or
    `t_stop` [s]."""
    sim.mark_feet()
    check = _RampCheck(sim, d, target, rate, max_force, crit)
    t0 = sim.t
    sim.tick_hooks.append(check)
    sim.set_push(target, 0.0 * d)
    t_end = min(t0 + max_force / rate + 0.05, t_stop)
    sim.run(t_end - sim.t, until=lambda s: check.fail is not None)
    sim.tick_hooks.remove(check)
    sim.set_push(None, None)
    az = math.degrees(math.atan2(d[1], d[0]))
    el = math.degrees(math.asin(max(-1.0, min(1.0, d[2]))))
    return PushResult([float(x) for x in d], round(az, 1), round(el, 1), round(float(check.survived), 2),
                      check.fail or "none", check.t,
                      check.detail or ("reached max force" if t_end < t_stop else "trajectory ended"),
                      round(check.ee_dev, 4))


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
