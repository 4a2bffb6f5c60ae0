"""An operator drives the robot by the velocity stick (issue 15, item 1; `roloma_sim.drive`): up the 8° ramp, stands on
it without creeping, turns round on it, walks back down, a square on the flat with turns in place; physical (joint torques only), the
feet on the terrain under them (`TeleopGait.terrain_targets`). `roloma drive` runs the long version (10 laps)."""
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
