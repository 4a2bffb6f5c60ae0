"""An operator drives the robot by the velocity stick (issue 15, item 1; `roloma_sim.drive`): up the 8° ramp, stands on
it without creeping, turns round on it, walks back down, a square on the flat with turns in place; physical (joint torques only), the
feet on the terrain under them (`TeleopGait.terrain_targets`); up beside the gate onto the ramp's landing, stands and
turns round there. `roloma drive` runs the long version (10 laps)."""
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
    import math

    from roloma_sim.drive import drive, ramp_route
    from roloma_sim.simulator import Simulator

    route = ramp_route(1, up_to=2.1, lane=-0.9)            # the landing: 1.39 to 2.79 m beyond the ramp's low end
    start = route[-1]
    sim = Simulator(robot, task="turn_wheel", mode="teleop", start_pose=(start.x, start.y, start.yaw))
    sim.run(2.0)
    landing_z = 1.4 * math.sin(math.radians(8.0))          # the ramp's top end (models/props/gate.xml)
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
