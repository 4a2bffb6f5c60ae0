"""`roloma soak` (issue 16, item 3) shortened to five runs: each walks the robot on /cmd_vel to a random pose near
the wheel, plans turn_wheel from the robot's actual state and executes it in one recorded running system; the
JSON summary and the recording agree that every run was done without a fall; each process's memory and open files
are reported at the start and the end."""
import json
import math
import os
import subprocess
import sys

import pytest

pytestmark = [pytest.mark.ros, pytest.mark.timeout(900)]


def test_soak_five_runs(tmp_path):
    from test.conftest import DOMAIN_ID

    env = {**os.environ, "ROS_DOMAIN_ID": str(DOMAIN_ID)}
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "soak", "--runs", "5", "--objective",
                          "baseline", "--rate-hz", "25", "--seed", "3", "--out", str(tmp_path / "soak"), "--json"],
                         capture_output=True, text=True, timeout=850, env=env)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    s = json.loads(out.stdout)                       # stdout is the JSON object alone
    assert s["ok"] and (s["runs"], s["succeeded"], s["falls"], s["grasp_failures"]) == (5, 5, 0, 0), s
    assert len(s["wheel_turned_deg"]) == 5 and min(s["wheel_turned_deg"]) >= 330.0, s["wheel_turned_deg"]
    assert 0 < s["solve_time_mean_s"] <= s["solve_time_p95_s"]
    poses = [r["walk"]["pose"] for r in s["results"]]
    a, b = poses[0], poses[1]
    assert math.hypot(a[0] - b[0], a[1] - b[1]) > 0.01 or abs(a[2] - b[2]) > math.radians(1.0)   # two stances
    for when in ("processes_start", "processes_end"):           # the nodes, each with its memory and open files
        names = {p["name"] for p in s[when].values()}
        assert {"roloma_planner.ros.nodes.planner", "roloma_planner.ros.nodes.simulator"} <= names, names
        assert all(p["rss_mb"] > 0 and p["fds"] > 0 for p in s[when].values())
    for r in s["results"]:       # (how close the walk came is reported, not asserted: the gait is issue 15's)
        assert r["walk"]["pose"] is not None and r["walk"]["error"][0] < 0.15, r["walk"]
        assert r["recorded"]["wheel_turned_deg"] >= 330.0 and not r["recorded"]["fell"], r["recorded"]
    assert (tmp_path / "soak" / "summary.json").is_file() and (tmp_path / "soak" / "bag" / "metadata.yaml").is_file()
