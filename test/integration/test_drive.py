"""An operator drives the robot by the velocity stick (issue 15, item 1; `roloma_sim.drive`): up the 8° ramp, stands on
it without creeping, turns round on it, walks back down, a square on the flat with turns in place; physical (joint torques only), the
feet on the terrain under them (`TeleopGait.terrain_targets`); up beside the gate onto the ramp's landing, stands and
turns round there; each way of the stick held on the flat. `roloma drive` runs the long version (10 laps)."""
import numpy as np
import pytest


def test_up_the_ramp_stand_and_back_down(robot):
    from roloma_sim.drive import drive, ramp_route
    from roloma_sim.simulator import Simulator

    route = ramp_route(1, flat_loop=1.0)
    start = route[-1]                                   # the route ends where it starts
    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=(start.x, start.y, start.yaw))
    sim.run(2.0)
    rep = drive(sim, route)
    legs = rep["legs"]
    print(f"[drive] {rep['distance_m']:.1f} m, velocity error rms {rep['velocity_error_rms']:.3f} m/s, tilt max "
          f"{rep['base_tilt_max_deg']:.1f} deg, creep on the ramp {1e3 * legs[0]['stand_creep_m']:.1f} mm")
    print("[drive] per stand: " + ", ".join(f"{100 * lg['stop_travel_m']:.1f} cm stop, {1e3 * lg['stand_creep_m']:.1f} mm creep" for lg in legs if lg["stand_creep_m"] is not None))
    assert rep["ok"] and not rep["fell"], [lg for lg in legs if not lg["reached"]]
    assert rep["ramp_ascents"] == 1
    assert legs[0]["surface_height_m"] > 0.06                 # stood up the ramp (0.6 m along it: 8.4 cm high)
    assert legs[1]["surface_height_m"] > 0.06 and legs[1]["reached"]     # turned round on it
    assert all(lg["stand_creep_m"] < 0.005 for lg in legs if lg["stand_creep_m"] is not None)   # stands still
    assert legs[2]["surface_height_m"] == pytest.approx(0.0)  # back down on the flat
    assert rep["velocity_error_rms"] < 0.2


def test_turns_round_and_back_on_the_ramp(robot):
    """Turning in place on the 8° ramp, 0.6 m up its middle: round and back twice (4 half-turns, standing between),
    no fall, each heading reached where it started. Without the gait's attitude feedback (`k_attitude` 0) the base
    rolled downhill once across the slope and the robot fell in the first half-turn."""
    import math

    from roloma_sim.drive import Waypoint, drive, ramp_route
    from roloma_sim.simulator import Simulator

    top = ramp_route(1)[0]                              # where the route stands and turns on the ramp
    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=(top.x, top.y, 0.0))
    sim.run(2.0)
    assert sim.terrain.surface(top.x, top.y)[0] > 0.06
    route = [Waypoint(top.x, top.y, yaw, 3.0) for yaw in (math.pi, 0.0, math.pi, 0.0)]
    rep = drive(sim, route)
    print(f"[ramp turns] tilt max {rep['base_tilt_max_deg']:.1f} deg, end errors "
          + ", ".join(f"{100 * lg['error_m']:.1f} cm" for lg in rep["legs"]))
    assert rep["ok"] and not rep["fell"]
    assert all(lg["error_m"] < 0.1 for lg in rep["legs"])
    assert rep["base_tilt_max_deg"] < 20.0


def test_onto_the_landing_stand_turn_round_and_back_down(robot):
    """Up the lane beside the gate (the ramp is 2 m wide; the lane's middle is 0.9 m right of the gate's line) over the
    slope break onto the landing, stand there with every foot on it, turn round on it, walk back down facing
    downhill, over the slope break again."""
    from roloma_sim.drive import drive, ramp_route
    from roloma_sim.simulator import Simulator

    route = ramp_route(1, up_to=2.1, lane=-0.9)            # the landing: 1.39 to 2.79 m beyond the ramp's low end
    start = route[-1]
    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=(start.x, start.y, start.yaw))
    sim.run(2.0)
    landing_z = next(p.centre[2] for p in sim.terrain.patches if p.name.endswith("_landing"))   # the gate's landing
    up = drive(sim, route[:1])
    feet_z = [sim.terrain.surface(p[0], p[1])[0] for p in sim.foot_positions()]
    stand = up["legs"][0]
    print(f"[landing] surface under the feet {np.round(feet_z, 3)} m, stop {100 * stand['stop_travel_m']:.1f} cm, "
          f"creep {1e3 * stand['stand_creep_m']:.1f} mm, tilt max {up['base_tilt_max_deg']:.1f} deg")
    assert up["ok"] and not up["fell"], up["legs"]
    assert feet_z == pytest.approx([landing_z] * 4, abs=1e-6)     # every foot on the landing
    assert stand["stand_creep_m"] < 0.005                        # stands still on it
    down = drive(sim, route[1:])
    legs = down["legs"]
    print(f"[landing] turned round: {100 * legs[0]['error_m']:.1f} cm, {legs[0]['error_deg']:.1f} deg; back down: "
          f"{100 * legs[1]['error_m']:.1f} cm; tilt max {down['base_tilt_max_deg']:.1f} deg")
    assert down["ok"] and not down["fell"], legs
    assert legs[0]["surface_height_m"] == pytest.approx(landing_z, abs=1e-6)   # turned round on the landing
    assert legs[1]["surface_height_m"] == pytest.approx(0.0)                   # back down on the flat


@pytest.mark.parametrize("stick", ["forward", "back", "left", "right", "turn left", "turn right"])
def test_each_way_of_the_stick_then_stop_and_stand(robot, stick):
    """On the flat, each way the operator's stick goes (`Simulator.set_command`, the /cmd_vel and /joy command):
    held for 3 s (sent at 10 Hz), the robot travels that way (heading frame: along it at least half the commanded distance,
    across it less than a quarter of that, or turns that way in place), then stops within STOP_S and stands
    still (< 5 mm of creep in 2 s)."""
    import math

    from roloma_sim.drive import SAMPLE_S, STOP_S, planar_pose as pose
    from roloma_sim.simulator import Simulator

    command = {"forward": (0.2, 0.0, 0.0), "back": (-0.2, 0.0, 0.0), "left": (0.0, 0.1, 0.0),
               "right": (0.0, -0.1, 0.0), "turn left": (0.0, 0.0, 0.3), "turn right": (0.0, 0.0, -0.3)}[stick]
    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=(-1.5, -1.5, 0.0))
    sim.run(2.0)
    x0, y0, yaw0 = pose(sim.robot_state()[0])
    duration = 3.0
    for _ in range(round(duration / SAMPLE_S)):          # held: a command lasts only its timeout (a deadman)
        sim.set_command(*command)
        sim.run(SAMPLE_S)
    sim.set_command(0.0, 0.0, 0.0)
    sim.run(STOP_S)
    q_stop = sim.robot_state()[0]
    sim.run(2.0)
    q_end = sim.robot_state()[0]
    x1, y1, yaw1 = pose(q_stop)
    c, s = math.cos(yaw0), math.sin(yaw0)
    along, across = c * (x1 - x0) + s * (y1 - y0), -s * (x1 - x0) + c * (y1 - y0)    # start's heading frame [m]
    turned = math.remainder(yaw1 - yaw0, 2 * math.pi)
    creep = float(np.linalg.norm(q_end[:3] - q_stop[:3]))
    print(f"[stick {stick}] moved {100 * along:+.1f} cm along, {100 * across:+.1f} cm across, turned "
          f"{math.degrees(turned):+.1f} deg; creep {1e3 * creep:.1f} mm")
    assert not sim.fell
    vx, vy, w = command
    travel = np.array([along, across])
    if w:
        assert math.copysign(1.0, turned) == math.copysign(1.0, w) and abs(turned) > 0.5 * abs(w) * duration
        assert np.linalg.norm(travel) < 0.1                      # in place
    else:
        want = np.array([vx, vy]) * duration
        u = want / np.linalg.norm(want)
        assert travel @ u > 0.5 * np.linalg.norm(want)            # that way
        assert abs(u[0] * travel[1] - u[1] * travel[0]) < 0.25 * np.linalg.norm(want)   # not another way
        assert abs(turned) < math.radians(10.0)
    assert creep < 0.005
