"""Scripted teleop drives in the simulator: an operator walks the robot through waypoints with the velocity stick
(`roloma_planner.operator.stick_command`, closed on the robot's pose as a person would by eye), in teleop, through
the same control loop as the running system. What the robot did is measured: distance walked, velocity tracking
(the command against the base's measured velocity, heading frame), foot slip, base tilt, falls, and how often it
went up a ramp.

    from roloma_sim.drive import Waypoint, drive, ramp_route
    report = drive(sim, ramp_route(laps=2))

Times are simulated seconds; poses (x [m], y [m], yaw [rad]) in the world.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from roloma_planner.model.geometry import quaternion_yaw
from roloma_planner.operator import pose_error, stick_command

SAMPLE_S = 0.1                 # [s] command and measurement period (an operator's 10 Hz stick)
ON_RAMP_HEIGHT = 0.06          # [m] the base is up a ramp when the surface under it is this high
OFF_RAMP_HEIGHT = 0.02         # [m] ... and back down below this
STOP_S = 2.0                   # [s] from the zero command to a stand (the trot's last steps, the sway settling)


@dataclass(frozen=True)
class Waypoint:
    """Walk to (x, y, yaw), then stand `stand_s` [s]; `face`: walk facing the direction of travel when farther than
    0.3 m (no sideways steps, e.g. on a ramp)."""

    x: float
    y: float
    yaw: float
    stand_s: float = 0.0
    face: bool = True


def planar_pose(q: np.ndarray) -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) of the base, world, from a configuration q (25)."""
    return float(q[0]), float(q[1]), quaternion_yaw(*(float(c) for c in q[3:7]))


def drive(sim, route: list[Waypoint], *, limits=(0.25, 0.12, 0.4), gains=(1.5, 1.5),
          tolerance=(0.05, math.radians(5.0)), leg_timeout_s: float = 60.0, progress=None) -> dict:
    """Drive `sim` (a `roloma_sim.simulator.Simulator` in teleop) along `route`. Returns {ok, legs: [{goal, reached,
    error_m, error_deg, t_s, surface_height_m (under the base at the end), stop_travel_m (how far the base moved in the
    STOP_S after the zero command), stand_creep_m (how far it moved while standing there after that; both None
    without a stand)}], distance_m, sim_s, velocity_error_rms / _max (m/s, planar: |v_cmd - v|),
    yaw_rate_error_rms (rad/s), foot_slip_max_m (the most any foot slid in a 0.1 s window), foot_slip_per_m (the
    worst foot's sliding per window, summed, per metre walked), base_tilt_max_deg, fell, ramp_ascents}; `ok`: every waypoint reached, no fall."""
    legs, dist, verr, werr = [], 0.0, [], []
    slip_max, slip_total, tilt_max, ascents, up = 0.0, 0.0, 0.0, 0, False
    q, _ = sim.robot_state()
    t_start = sim.t
    for i, wp in enumerate(route):
        goal = (wp.x, wp.y, wp.yaw)
        t0, reached, inside_since = sim.t, False, None
        while sim.t - t0 < leg_timeout_s and not sim.fell:
            pose = planar_pose(q)
            d, e = pose_error(pose, goal)
            if d < tolerance[0] and e < tolerance[1]:
                inside_since = sim.t if inside_since is None else inside_since
                if sim.t - inside_since >= 0.5:
                    reached = True
                    break
            else:
                inside_since = None
            cmd = stick_command(pose, goal, gains, limits, 0.3 if wp.face else None)
            sim.mark_feet()
            sim.set_command(*cmd)
            sim.run(SAMPLE_S)
            q1, _ = sim.robot_state()
            p1 = planar_pose(q1)
            c, s = math.cos(pose[2]), math.sin(pose[2])
            dx, dy = p1[0] - pose[0], p1[1] - pose[1]
            v = np.array([c * dx + s * dy, -s * dx + c * dy]) / SAMPLE_S          # heading frame, measured
            verr.append(float(np.linalg.norm(np.asarray(cmd[:2]) - v)))
            werr.append(abs(cmd[2] - math.remainder(p1[2] - pose[2], 2 * math.pi) / SAMPLE_S))
            dist += math.hypot(dx, dy)
            slip_max, slip_total = max(slip_max, sim.foot_slip()), slip_total + sim.foot_slip()
            tilt_max = max(tilt_max, math.degrees(sim.base_tilt()))
            h = sim.terrain.surface(p1[0], p1[1])[0]
            if not up and h > ON_RAMP_HEIGHT:
                up, ascents = True, ascents + 1
            elif up and h < OFF_RAMP_HEIGHT:
                up = False
            q = q1
        sim.set_command(0.0, 0.0, 0.0)
        creep, stop = None, None
        if wp.stand_s > 0 and not sim.fell:
            sim.run(min(STOP_S, wp.stand_s))                   # the trot comes to a stand
            q_stand, _ = sim.robot_state()
            stop = float(np.linalg.norm(q_stand[:3] - q[:3]))   # [m] during the stop
            sim.run(max(0.0, wp.stand_s - STOP_S))
            q, _ = sim.robot_state()
            creep = float(np.linalg.norm(q[:3] - q_stand[:3]))  # [m] while standing, after the stop
        d, e = pose_error(planar_pose(q), goal)
        legs.append({"goal": [wp.x, wp.y, wp.yaw], "reached": reached, "error_m": d, "error_deg": math.degrees(e),
                     "t_s": sim.t - t0, "surface_height_m": sim.terrain.surface(q[0], q[1])[0],
                     "stop_travel_m": stop, "stand_creep_m": creep})
        if progress is not None:
            progress(i + 1, len(route), dist)
        if sim.fell:
            break
    return {"ok": bool(all(lg["reached"] for lg in legs) and len(legs) == len(route) and not sim.fell),
            "legs": legs, "distance_m": dist, "sim_s": sim.t - t_start,
            "velocity_error_rms": float(np.sqrt(np.mean(np.square(verr)))) if verr else 0.0,
            "velocity_error_max": float(np.max(verr)) if verr else 0.0,
            "yaw_rate_error_rms": float(np.sqrt(np.mean(np.square(werr)))) if werr else 0.0,
            "foot_slip_max_m": slip_max, "foot_slip_per_m": slip_total / max(dist, 1e-9),
            "base_tilt_max_deg": tilt_max, "fell": bool(sim.fell),
            "ramp_ascents": ascents}


def ramp_route(laps: int = 1, *, ramp_start=None, up_to: float = 0.6, below: float = 1.5, lane: float = 0.0,
               flat_loop: float = 0.0, stand_s: float = 4.0) -> list[Waypoint]:
    """Laps up and down a ramp whose low end is at `ramp_start` (x, y [m]; uphill along +x): from `below` [m] before
    it, walk up to `up_to` [m] beyond its low end (past the ramp's 1.39 m: on the landing), stand, turn round there,
    walk down, turn round, stand; all along the line `lane` [m] to the left of the ramp's start (the gate's ramp:
    -0.9 is the middle of its lane beside the gate, 0 the line up to the gate). With flat_loop > 0 each lap
    ends with a square of that side [m] walked on the flat behind the ramp (more metres, and turns on flat ground).
    Default ramp: config/facility.yaml's gate. The route ends where it starts, facing uphill: its last waypoint is
    where to start the robot."""
    if ramp_start is None:
        from roloma_sim.settings import FacilitySettings

        ramp_start = FacilitySettings.load().gate[:2]
    x0, y0 = ramp_start[0], ramp_start[1] + lane
    start, top = (x0 - below, y0), (x0 + up_to, y0)
    route = []
    for _ in range(int(laps)):
        route += [Waypoint(top[0], top[1], 0.0, stand_s), Waypoint(top[0], top[1], math.pi, stand_s),
                  Waypoint(start[0], start[1], math.pi, stand_s), Waypoint(start[0], start[1], 0.0, stand_s)]
        if flat_loop > 0:
            a = float(flat_loop)
            route += [Waypoint(start[0], start[1], math.pi), Waypoint(start[0] - a, start[1], math.pi),
                      Waypoint(start[0] - a, start[1] + a, 0.5 * math.pi), Waypoint(start[0], start[1] + a, 0.0),
                      Waypoint(start[0], start[1], -0.5 * math.pi), Waypoint(start[0], start[1], 0.0, stand_s)]
    return route
