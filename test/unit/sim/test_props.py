"""The task props: MJCF files under models/props/, sized and attached into the scene (roloma_sim.props)."""
from __future__ import annotations

import math
import warnings

import mujoco
import numpy as np
import pytest

from roloma_planner import config
from roloma_sim import props as P
from roloma_sim.scene import Scene

OBJ = mujoco.mjtObj


def _build(robot, placements):
    sc = Scene(robot, visual=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")          # e.g. MuJoCo's warning about attaching without a prefix
        infos = P.build_props(sc, placements)
        m, d = sc.compile()
    return sc, m, d, infos


def _id(m, kind, name):
    i = mujoco.mj_name2id(m, kind, name)
    assert i >= 0, name
    return i


def test_models_dir_checkout_env_and_installed_fallback(monkeypatch, tmp_path):
    assert config.models_dir() == config.repo_root() / "models"
    for kind in P.KINDS:
        assert P.prop_file(kind).is_file()
    monkeypatch.setenv("ROLOMA_MODELS_DIR", str(tmp_path))
    assert config.models_dir() == tmp_path
    monkeypatch.delenv("ROLOMA_MODELS_DIR")
    monkeypatch.setattr(config, "_REPO_ROOT", tmp_path)           # an installed package: no checkout
    assert config.models_dir().parts[-3:] == ("share", "roloma", "models")
    with pytest.raises(ValueError, match="unknown prop kind"):
        P.prop_file("crate")


def test_default_layout_names_and_structure(robot):
    sc, m, d, infos = _build(robot, P.default_layout(robot, "turn_wheel"))
    assert [i.name for i in infos] == ["wheel", "lever", "gate", "bucket", "object"]
    for info in infos:
        _id(m, OBJ.mjOBJ_SITE, info.target_site)
        for j in info.joints:
            assert m.jnt_type[_id(m, OBJ.mjOBJ_JOINT, j)] == mujoco.mjtJoint.mjJNT_HINGE
        for gp in info.grasps:
            assert m.site_bodyid[_id(m, OBJ.mjOBJ_SITE, gp.name)] == _id(m, OBJ.mjOBJ_BODY, gp.body)
    by = {i.name: i for i in infos}
    assert by["wheel"].joints == ["wheel_hinge"] and by["wheel"].exclude_bodies == ["wheel", "wheel_handle"]
    assert [(g.body, g.kind) for g in by["wheel"].grasps] == [("wheel_handle", "connect")]
    assert [(g.body, g.kind) for g in by["bucket"].grasps] == [("bucket_handle", "weld")]
    assert by["bucket"].free_bodies == ["bucket_handle", "bucket_bucket"] and by["object"].free_bodies == ["object"]
    assert by["lever"].initial_qpos == {"lever_hinge": pytest.approx(math.radians(60.0))}
    _id(m, OBJ.mjOBJ_JOINT, "wheel_handle_spin")
    _id(m, OBJ.mjOBJ_TENDON, "bucket_rope")
    _id(m, OBJ.mjOBJ_GEOM, "gate_ramp")
    names = [mujoco.mj_id2name(m, t, i) or "" for t, n in ((OBJ.mjOBJ_BODY, m.nbody), (OBJ.mjOBJ_GEOM, m.ngeom),
                                                          (OBJ.mjOBJ_SITE, m.nsite), (OBJ.mjOBJ_JOINT, m.njnt))
             for i in range(n)]
    assert not [n for n in names if "/" in n]                 # no attach prefix left
    assert m.nnumeric == 0 and m.nexclude == 4                 # parameters not attached; the files' exclusions
    assert set(sc.props) >= {"wheel_stand", "wheel", "wheel_handle", "bucket_frame", "object"}
    # contact parameters from the sim config, contact bits from the files (the knob is visual only)
    knob, rim = _id(m, OBJ.mjOBJ_GEOM, "wheel_knob"), _id(m, OBJ.mjOBJ_GEOM, "wheel_rim0")
    assert (m.geom_contype[knob], m.geom_conaffinity[knob]) == (0, 0)
    assert (m.geom_contype[rim], m.geom_conaffinity[rim]) == (1, 1)
    assert m.geom_friction[rim][0] == pytest.approx(robot.mu)
    assert np.allclose(m.geom_solref[rim], sc.contact["solref"])


def test_wheel_and_lever_follow_the_task_parameters(robot):
    wheel = P.task_placement(robot, "turn_wheel", params={"radius": 0.2, "start_angle_deg": 30.0})
    lever = P.task_placement(robot, "pull_lever", params={"length": 0.25, "rest_angle_deg": 45.0,
                                                          "final_angle_deg": -30.0})
    assert wheel.params == {"radius": 0.2, "start_angle_deg": 30.0}
    sc, m, d, infos = _build(robot, [wheel, lever])
    R, c = np.asarray(wheel.rotation), np.asarray(wheel.position)
    knob = R.T @ (d.site_xpos[_id(m, OBJ.mjOBJ_SITE, "wheel_grasp")] - c)
    assert np.allclose(knob, [0.2 * math.cos(math.radians(30)), 0.2 * math.sin(math.radians(30)), 0.0], atol=1e-12)
    rim = R.T @ (d.geom_xpos[_id(m, OBJ.mjOBJ_GEOM, "wheel_rim3")] - c)
    assert np.linalg.norm(rim) == pytest.approx(0.2 * math.cos(math.pi / 16), abs=1e-9)   # a chord's middle
    assert m.body_inertia[_id(m, OBJ.mjOBJ_BODY, "wheel")] == pytest.approx([0.04, 0.04, 0.08])   # ring, 2 kg
    j = _id(m, OBJ.mjOBJ_JOINT, "lever_hinge")
    assert m.jnt_range[j] == pytest.approx(np.radians([-40.0, 45.0]))
    assert m.qpos_spring[m.jnt_qposadr[j]] == pytest.approx(math.radians(90.0))
    grasp = d.site_xpos[_id(m, OBJ.mjOBJ_SITE, "lever_grasp")] - np.asarray(lever.position)
    assert np.linalg.norm(grasp) == pytest.approx(0.25, abs=1e-12)


def test_props_stand_on_the_mujoco_floor(robot):
    sc, m, d, infos = _build(robot, P.default_layout(robot, None, props=("gate", "bucket", "object")))
    floor = -robot.foot_radius
    box = _id(m, OBJ.mjOBJ_GEOM, "object_box")
    assert d.geom_xpos[box][2] - m.geom_size[box][2] == pytest.approx(floor + 0.001)
    bottom = _id(m, OBJ.mjOBJ_GEOM, "bucket_bucket_bottom")
    assert d.geom_xpos[bottom][2] - m.geom_size[bottom][2] == pytest.approx(floor + 0.001)
    ramp = _id(m, OBJ.mjOBJ_GEOM, "gate_ramp")
    n = d.geom_xmat[ramp].reshape(3, 3)[:, 2]
    assert math.degrees(math.acos(n[2])) == pytest.approx(8.0)
    # the planner's ramp surface (through the ramp's low end at the placement, z = 0) lies foot_radius above
    # the box's top face along its normal
    top = d.geom_xpos[ramp] + m.geom_size[ramp][2] * n
    assert float(n @ (top - np.array([0.6, -3.0, 0.0]))) == pytest.approx(-robot.foot_radius)
    gate = next(i for i in infos if i.name == "gate")
    assert gate.params["incline_deg"] == pytest.approx(8.0)


def test_a_second_prop_of_a_kind_gets_its_own_names(robot):
    wheel = P.task_placement(robot, "turn_wheel")
    other = P.PropPlacement("wheel2", "wheel", np.asarray(wheel.position) + [0.0, 2.5, 0.0], wheel.rotation,
                            {"radius": 0.1})
    sc, m, d, infos = _build(robot, [wheel, other])
    assert infos[1].joints == ["wheel2_hinge"] and infos[1].target_site == "wheel2_target"
    assert infos[1].exclude_bodies == ["wheel2", "wheel2_handle"]
    for n in ("wheel2_stand", "wheel2_handle", "wheel_stand"):
        _id(m, OBJ.mjOBJ_BODY, n)
    pairs = {(int(s) >> 16, int(s) & 0xFFFF) for s in m.exclude_signature}
    b = lambda n: _id(m, OBJ.mjOBJ_BODY, n)          # noqa: E731
    assert pairs == {(b("wheel_stand"), b("wheel")), (b("wheel_stand"), b("wheel_handle")),
                     (b("wheel2_stand"), b("wheel2")), (b("wheel2_stand"), b("wheel2_handle"))}
    with pytest.raises(ValueError, match="already exist"):
        P.build_props(sc, [wheel])
    with pytest.raises(ValueError, match="unknown parameters"):
        P.build_props(Scene(robot, visual=False), [P.PropPlacement("gate", "gate", [0, 0, 0], params={"width": 1})])


def test_task_placement_from_a_trajectory_meta_needs_no_task_object(robot, monkeypatch):
    default = P.task_placement(robot, "pull_lever")
    import roloma_planner.tasks as tasks

    monkeypatch.setattr(tasks, "get_task", lambda name: pytest.fail("task object asked"))
    meta = {"length": 0.3, "rest_angle_deg": 60.0, "final_angle_deg": -20.0, "duration": 4.0,
            "target_position": list(default.position), "target_rotation": np.asarray(default.rotation).tolist()}
    pl = P.task_placement(robot, "pull_lever", params=meta, target_position=meta["target_position"],
                          target_rotation=meta["target_rotation"])
    assert pl.params == default.params and np.allclose(pl.position, default.position)


def test_scene_with_props_exports_and_reloads(robot, tmp_path):
    sc, m, d, infos = _build(robot, P.default_layout(robot, "pull_lever"))
    m2 = mujoco.MjModel.from_xml_path(str(sc.to_mjcf(tmp_path / "scene.xml")))
    for k in ("nbody", "njnt", "ngeom", "nsite", "ntendon", "nexclude", "nq"):
        assert getattr(m2, k) == getattr(m, k), k
    assert np.allclose(m2.body_mass, m.body_mass) and np.allclose(m2.jnt_range, m.jnt_range, atol=1e-9)
    assert np.allclose(m2.tendon_range, m.tendon_range) and np.allclose(m2.geom_size, m.geom_size, atol=1e-9)


def test_the_bucket_follows_the_rope_pull_task(robot):
    """pull_rope's prop: the handle at the task's target (its height from the target), the pulley where the task's
    rope load pulls towards, the bucket's mass as asked; the rope taut with its slack only."""
    pl = P.task_placement(robot, "pull_rope", params={"bucket_mass": 3.1, "pulley_distance": 1.2})
    sc, m, d, infos = _build(robot, [pl])
    mujoco.mj_forward(m, d)
    tgt = np.asarray(pl.position, dtype=float)
    assert d.site_xpos[_id(m, OBJ.mjOBJ_SITE, "bucket_grasp")] == pytest.approx(tgt, abs=1e-9)
    assert d.site_xpos[_id(m, OBJ.mjOBJ_SITE, "bucket_target")] == pytest.approx(tgt, abs=1e-9)
    yaw = pl.rotation[:2, 0]
    inlet = d.site_xpos[_id(m, OBJ.mjOBJ_SITE, "bucket_pulley_in")]
    assert inlet[:2] == pytest.approx(tgt[:2] + 1.2 * yaw) and inlet[2] == pytest.approx(tgt[2] + 0.5)
    assert m.body_mass[_id(m, OBJ.mjOBJ_BODY, "bucket_bucket")] == pytest.approx(3.1)
    rope = _id(m, OBJ.mjOBJ_TENDON, "bucket_rope")
    assert m.tendon_range[rope][1] - d.ten_length[rope] == pytest.approx(P.prop_parameters("bucket")["rope_slack"],
                                                                         abs=2e-3)
    # the wheel and the lever stand clear of the bucket's footprint when it is in front of the robot
    layout = P.default_layout(robot, "pull_rope")
    bucket = next(p for p in layout if p.kind == "bucket")
    assert all(P._footprint_gap(bucket, p) > P.MIN_PROP_GAP for p in layout if p.kind in ("wheel", "lever"))


def test_the_object_follows_the_pick_up_task(robot):
    """pick_up's prop: the handle (grasp and target sites) at the task's target, the box under it standing 1 mm above
    the MuJoCo floor, the mass the task plans with and a solid box's inertia; the wheel and the lever clear of it."""
    pl = P.task_placement(robot, "pick_up", params={"object_mass": 2.5, "target_in_base": {
        "position": [0.7, 0.1, 0.3], "rpy_deg": [0.0, 0.0, 0.0]}})
    sc, m, d, infos = _build(robot, [pl])
    mujoco.mj_forward(m, d)
    tgt = np.asarray(pl.position, dtype=float)
    assert tgt[2] == pytest.approx(0.3)
    for site in ("object_grasp", "object_target"):
        assert d.site_xpos[_id(m, OBJ.mjOBJ_SITE, site)] == pytest.approx(tgt, abs=1e-9)
    box = _id(m, OBJ.mjOBJ_GEOM, "object_box")
    assert d.geom_xpos[box][2] - m.geom_size[box][2] == pytest.approx(-robot.foot_radius + 0.001)
    body = _id(m, OBJ.mjOBJ_BODY, "object")
    assert m.body_mass[body] == pytest.approx(2.5)
    a, b, c = 2 * m.geom_size[box]
    assert m.body_inertia[body] == pytest.approx(2.5 / 12 * np.array([b * b + c * c, a * a + c * c, a * a + b * b]))
    assert infos[0].free_bodies == ["object"] and infos[0].grasps[0].kind == "weld"
    layout = P.default_layout(robot, "pick_up")
    obj = next(p for p in layout if p.kind == "object")
    assert all(P._footprint_gap(obj, p) > P.MIN_PROP_GAP for p in layout if p.kind in ("wheel", "lever"))
    with pytest.raises(ValueError, match="handle_height"):
        _build(robot, [P.PropPlacement("object", "object", [1, 0, 0], params={"handle_height": 0.05})])
