"""The mission file (roloma_planner/mission.py) and the facility it walks through (config/facility.yaml,
roloma_sim.props.facility_layout): the default mission's walking path keeps clear of every prop, each task's prop
stands at its station, and a bad mission file is refused with one line naming what is wrong (`roloma mission`
exits 2)."""
import subprocess
import sys

import numpy as np
import pytest

from roloma_planner.mission import load_mission
from roloma_planner.schema import ConfigError


def test_the_default_mission_and_its_facility(robot):
    from roloma_sim.props import _footprint, facility_layout
    from roloma_sim.settings import FacilitySettings

    m = load_mission()
    assert [lg.kind for lg in m.legs].count("task") == 4
    assert {lg.task for lg in m.legs if lg.task} == {"turn_wheel", "pull_lever", "push_gate", "pick_up"}
    fac = FacilitySettings.load()
    layout = facility_layout(robot)
    props = {pl.name: pl for pl in layout}
    # each task leg is asked where the mission's walk ended: at that task's station
    pose = list(m.start)
    for lg in m.legs:
        if lg.kind == "walk":
            pose = list(lg.walk[-1])
        else:
            assert pose == pytest.approx(fac.stations[lg.task]), lg.name
    # the walking path (straight segments between waypoints) keeps 0.5 m from every prop on the ground (the
    # robot's half length is 0.45 m); the gate's ramp is walked on, so only its post and panel count
    obstacles = [p for name, pl in props.items() if name != "gate" for p in _footprint(pl)]
    obstacles.append(np.asarray(props["gate"].position[:2]) + [1.65, 0.3])          # the gate's hinge post
    pose = np.asarray(m.start[:2], dtype=float)
    for lg in (lg for lg in m.legs if lg.kind == "walk"):
        for w in lg.walk:
            b = np.asarray(w[:2], dtype=float)
            for o in obstacles:
                d = b - pose
                s = np.clip(np.dot(o - pose, d) / max(np.dot(d, d), 1e-12), 0.0, 1.0)
                assert np.linalg.norm(pose + s * d - o) > 0.5, (lg.name, w, o)
            pose = b
    # the props are metres apart: walking between them is part of the mission
    hung = [np.asarray(props[k].position[:2]) for k in ("wheel", "lever", "object")]
    assert min(np.linalg.norm(a - b) for i, a in enumerate(hung) for b in hung[i + 1:]) > 2.5


@pytest.mark.parametrize("text, match", [
    ("description: x\nstart: [0, 0]\nwalk_limits: [0.2, 0.1, 0.3]\nwalk_tolerance: [0.05, 5]\nlegs: []\n",
     "start is"),
    ("description: x\nstart: [0, 0, 0]\nwalk_limits: [0.2, 0.1, 0.3]\nwalk_tolerance: [0.05, 5]\n"
     "legs: [{name: a, task: fly}]\n", "unknown task 'fly'"),
    ("description: x\nstart: [0, 0, 0]\nwalk_limits: [0.2, 0.1, 0.3]\nwalk_tolerance: [0.05, 5]\n"
     "legs: [{name: a, task: turn_wheel, walk: [[0, 0, 0]]}]\n", "either walk"),
    ("description: x\nstart: [0, 0, 0]\nwalk_limits: [0.2, 0.1, 0.3]\nwalk_tolerance: [0.05, 5]\n"
     "legs: [{name: a, walk: [[0, 0]]}]\n", "waypoints"),
    ("description: x\nstart: [0, 0, 0]\nwalk_limits: [0.2, 0.1, 0.3]\nwalk_tolerance: [0.05, 5]\n"
     "legs: [{name: a, walk: [[0, 0, 0]], speed: 2}]\n", "speed"),
    ("legs: [", "not YAML"),
])
def test_bad_mission_files_are_refused(tmp_path, text, match):
    f = tmp_path / "m.yaml"
    f.write_text(text)
    with pytest.raises(ConfigError, match=match):
        load_mission(f)


def test_roloma_mission_exits_2_on_a_bad_file(tmp_path):
    f = tmp_path / "m.yaml"
    f.write_text("legs: 3\n")
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "mission", str(f)], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert out.stderr.strip().count("\n") == 0 and "missing key" in out.stderr
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "mission", str(tmp_path / "none.yaml")],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2 and "no mission file" in out.stderr

