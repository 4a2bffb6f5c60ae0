"""A shortened mission (issue 15, item 5): `roloma mission --legs 2 --json` on the default mission launches the system
in the facility layout, turns the wheel where the robot starts and walks to the lever's station on /cmd_vel; every
leg is done, judged from the robot, and the recording alone shows the wheel's hinge angle (/roloma/prop_joints)."""
import json
import math
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_a_shortened_mission_completes_every_leg(tmp_path):
    from roloma_planner.ros.bag import read_messages
    from roloma_planner.system.processes import isolated_ros_env
    from test.conftest import DOMAIN_ID

    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "mission", "--legs", "2", "--no-video",
                          "--json", "--out", str(tmp_path)], capture_output=True, text=True, timeout=840,
                         env=isolated_ros_env(DOMAIN_ID))
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    s = json.loads(out.stdout)
    print("[mission over ROS] " + "; ".join(f"{lg['name']}: {lg['measured']}" for lg in s["legs"]))
    assert s["ok"] and [lg["name"] for lg in s["legs"]] == ["turn the wheel", "walk to the lever"]
    wheel, walk = s["legs"]
    assert wheel["ok"] and wheel["outcome"]["done"] and wheel["recorded"]["done"]
    assert walk["ok"] and walk["error_m"] < 0.1 and not walk["fell"]
    assert walk["pose"][1] == pytest.approx(3.0, abs=0.1)              # at the lever's station, 3 m away
    hinge = [dict(zip(m.name, m.position))["wheel_hinge"] for _, _, m in read_messages(tmp_path / "bag",
                                                                                        ["/roloma/prop_joints"])]
    assert math.degrees(max(hinge) - min(hinge)) >= 330.0
