"""The robot climbs the ramp in the running system (issue 15, item 1): `roloma launch --headless --record` with the
robot starting before the ramp (the simulator's start_x / start_y), an operator walks it up on /cmd_vel closed on
/odom (`walk_to`, facing the way it walks); the climb is read from the recording's odometry: the base rose with the ramp
and pitched with it."""
import math

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(600)]


def test_the_robot_climbs_the_ramp_on_cmd_vel(tmp_path):
    import numpy as np

    from roloma_planner.ros.bag import read_messages
    from roloma_planner.ros.client import walk_to
    from roloma_planner.ros.settings import load_system_settings
    from test.conftest import DOMAIN_ID
    from test.ros.launched import launched_system, stop, system_config_for

    bag = tmp_path / "bag"
    with launched_system(bag, "--config", system_config_for(None, tmp_path, start_x=-0.9, start_y=-3.0)) as launcher:
        walk = walk_to(1.2, -3.0, 0.0, tolerance=(0.05, math.radians(5.0)), timeout=120.0, limits=(0.25, 0.12, 0.4),
                       face_beyond=0.3, domain=DOMAIN_ID)
        assert stop(launcher) == 0, launcher.lines[-20:]
    print(f"[ramp over ROS] {walk}")
    assert walk["reached"], walk
    topic = load_system_settings().topics.odom
    odom = [(m.pose.pose.position, m.pose.pose.orientation) for _, _, m in read_messages(bag, [topic])]
    assert len(odom) > 100
    z = np.array([p.z for p, _ in odom])
    x = np.array([p.x for p, _ in odom])
    pitch = np.array([math.degrees(math.asin(max(-1.0, min(1.0, 2.0 * (o.w * o.y - o.z * o.x))))) for _, o in odom])
    top = x > 1.0
    print(f"[ramp over ROS] base z {z[0]:.3f} -> {z[top].mean():.3f} m, pitch on top {pitch[top].mean():.1f} deg")
    assert z[top].mean() - z[0] > 0.06                          # up the ramp (8.4 cm at 0.6 m along it)
    assert -pitch[top].mean() == pytest.approx(8.0, abs=2.0)     # nose up with the ramp (pitch about y: negative)
    assert z.min() > 0.35                                        # never fell
