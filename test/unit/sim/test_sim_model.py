"""MuJoCo model (roloma_sim) vs the Pinocchio model (roloma_planner): same multibody system."""
from __future__ import annotations

import warnings

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from roloma_sim import pin_mujoco as cv
from roloma_sim import meshes
from roloma_sim.model import COLLISION_GROUP, VISUAL_GROUP, build_robot_spec, robot_map
from roloma_sim.scene import Scene

N_STATES = 25
TOL = 1e-9


@pytest.fixture(scope="module")
def bare(robot):
    """Robot alone (no floor, no visuals), all constraints (contacts, limits) disabled."""
    m = build_robot_spec(robot, visual=False).compile()
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    return m, mujoco.MjData(m)


@pytest.fixture(scope="module")
def scene(robot):
    sc = Scene(robot)
    sc.compile()
    return sc


def _states(robot, n=N_STATES, seed=1):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = robot.random_configuration(rng, joint_spread=0.5)
        v = rng.normal(scale=1.0, size=robot.nv)
        yield q, v


def _rel(err, ref):
    return float(np.max(np.abs(err)) / max(1.0, float(np.max(np.abs(ref)))))


def test_dynamics_match_pinocchio(robot, bare):
    m, d = bare
    pm, pd = robot.model, robot.model.createData()
    M = np.zeros((m.nv, m.nv))
    worst = dict(M=0.0, nle=0.0, aba=0.0, sites=0.0)
    frames = (*robot.foot_frames, robot.ee_frame)
    rm = robot_map(m, robot)
    for q, v in _states(robot):
        d.qpos[:] = cv.q_to_qpos(q)
        d.qvel[:] = cv.v_to_qvel(q, v)
        d.ctrl[:] = 0.0
        mujoco.mj_forward(m, d)
        mujoco.mj_fullM(m, d, M)
        M_pin = pin.crba(pm, pd, q)
        M_pin = np.triu(M_pin) + np.triu(M_pin, 1).T
        nle = pin.nle(pm, pd, q, v)
        assert np.allclose(nle, pin.rnea(pm, pd, q, v, np.zeros(pm.nv)))
        a = pin.aba(pm, pd, q, v, np.zeros(pm.nv))
        worst["M"] = max(worst["M"], _rel(cv.mass_matrix_mj_to_pin(q, M) - M_pin, M_pin))
        worst["nle"] = max(worst["nle"], _rel(cv.bias_mj_to_pin(q, v, d.qfrc_bias, M) - nle, nle))
        worst["aba"] = max(worst["aba"], _rel(cv.qacc_to_a(q, v, d.qacc) - a, a))
        # and the other way round: Pinocchio's a converted to qacc
        worst["aba"] = max(worst["aba"], _rel(cv.a_to_qacc(q, v, a) - d.qacc, d.qacc))
        pin.framesForwardKinematics(pm, pd, q)
        for f in frames:
            oMf = pd.oMf[robot.frame_id(f)]
            sid = rm.sites[f]
            worst["sites"] = max(worst["sites"], float(np.max(np.abs(d.site_xpos[sid] - oMf.translation))))
            assert np.allclose(d.site_xmat[sid].reshape(3, 3), oMf.rotation, atol=TOL)
    print("max relative errors:", {k: f"{e:.1e}" for k, e in worst.items()})
    for k, e in worst.items():
        assert e < TOL, f"{k}: {e:.3e}"


def test_conversions_roundtrip(robot):
    rng = np.random.default_rng(3)
    for q, v in _states(robot, 5):
        a = rng.normal(size=robot.nv)
        assert np.allclose(cv.qpos_to_q(cv.q_to_qpos(q)), q, atol=1e-15)
        assert np.allclose(cv.qvel_to_v(q, cv.v_to_qvel(q, v)), v, atol=1e-14)
        assert np.allclose(cv.qacc_to_a(q, v, cv.a_to_qacc(q, v, a)), a, atol=1e-13)
        T = cv.velocity_map(q)
        assert np.allclose(T @ v, cv.v_to_qvel(q, v), atol=1e-14)
        f = rng.normal(size=robot.nv)
        assert np.allclose(cv.force_pin_to_mj(q, cv.force_mj_to_pin(q, f)), f, atol=1e-14)
        # power invariance: f_mj . qvel == f_pin . v
        assert np.isclose(f @ cv.v_to_qvel(q, v), cv.force_mj_to_pin(q, f) @ v, atol=1e-12)
        R = cv.base_rotation(q)
        assert np.allclose(R, pin.Quaternion(q[3:7]).matrix(), atol=1e-14)


def test_mass_inertia_armature_actuators(robot, scene):
    m = scene.model
    assert abs(float(m.body_mass.sum()) - robot.mass) < TOL
    assert abs(robot.mass - 35.693) < 1e-3
    rm = scene.robot_map
    pm = robot.model
    for j in range(1, pm.njoints):
        b = rm.bodies[j]
        assert abs(m.body_mass[b] - pm.inertias[j].mass) < 1e-12
    # joints in Pinocchio order, armature, no damping / friction
    dofs = slice(rm.dof_adr + 6, rm.dof_adr + 6 + robot.nj)
    assert np.allclose(m.dof_armature[dofs], robot.armature, atol=0)
    assert np.allclose(m.dof_armature[dofs], pm.armature[6:], atol=0)
    assert np.all(m.dof_damping[dofs] == 0) and np.all(m.dof_frictionloss[dofs] == 0)
    for i, name in enumerate(robot.joint_names):
        jid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert m.jnt_qposadr[jid] == rm.qpos_adr + 7 + i and m.jnt_dofadr[jid] == rm.dof_adr + 6 + i
        assert np.allclose(m.jnt_range[jid], [robot.q_lower[i], robot.q_upper[i]], atol=1e-12)
    # torque motors, same order, +-tau_max, gear 1
    assert m.nu == robot.nj
    assert np.allclose(m.actuator_ctrlrange[rm.actuators], np.c_[-robot.tau_max, robot.tau_max], atol=0)
    assert np.all(m.actuator_ctrllimited[rm.actuators] == 1)
    assert np.allclose(m.actuator_gear[rm.actuators, 0], 1.0)
    for i, a in enumerate(rm.actuators):
        assert m.actuator_trnid[a, 0] == mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, robot.joint_names[i])
    assert m.opt.timestep == pytest.approx(0.001)


def test_geoms_groups_and_collision_bits(robot, scene):
    m, rm = scene.model, scene.robot_map
    robot_bodies = set(rm.bodies.values())
    n_vis = n_col = 0
    for g in range(m.ngeom):
        if m.geom_bodyid[g] not in robot_bodies:
            continue
        if m.geom_group[g] == VISUAL_GROUP:
            assert m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0
            n_vis += 1
        else:
            assert m.geom_group[g] == COLLISION_GROUP
            assert m.geom_contype[g] == 1 and m.geom_conaffinity[g] == 0
            n_col += 1
    assert n_vis >= 30 and n_col >= 40
    # foot spheres centred on the foot frames
    for f in robot.foot_frames:
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{f}_contact")
        assert m.geom_size[gid, 0] == robot.foot_radius
        assert np.allclose(scene.data.geom_xpos[gid], scene.data.site_xpos[rm.sites[f]], atol=1e-12)
        assert m.geom_friction[gid, 0] == pytest.approx(robot.mu)


def test_standing_feet_touch_floor(robot, scene):
    m = scene.model
    d = mujoco.MjData(m)
    scene.set_state(d, robot.q_standing)
    floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert m.geom_pos[floor, 2] == pytest.approx(-robot.foot_radius)
    feet = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"{f}_contact") for f in robot.foot_frames]
    for g in feet:
        dist = mujoco.mj_geomDistance(m, d, g, floor, 0.05, None)
        assert abs(dist) < 1e-3, dist
    # settle 0.3 s under joint PD + static feed-forward: 4 foot contacts, penetration < 1 mm, no others
    pm, pd = robot.model, robot.model.createData()
    q0 = robot.q_standing
    pin.computeJointJacobians(pm, pd, q0)
    pin.framesForwardKinematics(pm, pd, q0)
    J = np.vstack([pin.getFrameJacobian(pm, pd, robot.frame_id(f), pin.LOCAL_WORLD_ALIGNED)[:3]
                   for f in robot.foot_frames])
    g = pin.computeGeneralizedGravity(pm, pd, q0)
    f = np.linalg.lstsq(J[:, :6].T, g[:6], rcond=None)[0]
    tau_ff = (g - J.T @ f)[6:]
    kp, kd = np.full(robot.nj, 200.0), np.full(robot.nj, 5.0)
    for k in range(300):
        if k % 2 == 0:
            q, v = scene.get_state(d)
            scene.set_torques(d, tau_ff + kp * (q0[7:] - q[7:]) - kd * v[6:])
        mujoco.mj_step(m, d)
    pairs = {tuple(sorted((d.contact[i].geom1, d.contact[i].geom2))) for i in range(d.ncon)}
    assert pairs == {tuple(sorted((g_, floor))) for g_ in feet}
    pen = -min(d.contact[i].dist for i in range(d.ncon))
    assert 0 <= pen < 1e-3, pen
    q, _ = scene.get_state(d)
    assert abs(q[2] - q0[2]) < 2e-3


def test_no_self_collisions(robot):
    sc = Scene(robot, visual=False, floor=False)
    m, d = sc.compile()
    for q, _ in _states(robot, 5, seed=7):
        sc.set_state(d, q)
        assert d.ncon == 0


def test_mjcf_export_reloads(robot, scene, tmp_path):
    for copy in (False, True):
        path = scene.to_mjcf(tmp_path / f"scene_{copy}" / "scene.xml", copy_meshes=copy)
        m2 = mujoco.MjModel.from_xml_path(str(path))
        m = scene.model
        assert (m2.nq, m2.nv, m2.nbody, m2.ngeom, m2.nu, m2.nmesh) == (m.nq, m.nv, m.nbody, m.ngeom, m.nu, m.nmesh)
        assert abs(float(m2.body_mass.sum()) - robot.mass) < TOL
        assert np.allclose(m2.body_inertia, m.body_inertia, rtol=1e-12, atol=1e-15)
        assert np.allclose(m2.dof_armature, m.dof_armature) and np.allclose(m2.actuator_ctrlrange, m.actuator_ctrlrange)


def test_scene_state_and_ramp(robot):
    sc = Scene(robot, visual=False)
    incline, pos = 0.3, np.array([2.0, 1.0, 0.2])
    sc.add_ramp("ramp", pos=pos, incline=incline, size=(2.0, 1.0), yaw=0.5, thickness=0.04)

    def build(scene, body):
        scene.env_geom(body, name="crate_box", type="box", size=(0.1, 0.1, 0.1))
        body.add_freejoint()
        scene.set_inertia(body, 2.0, (0.013, 0.013, 0.013))

    sc.add_prop("crate", build, pos=(-2.0, 0.0, 0.2))
    m, d = sc.compile()
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "ramp")
    n = d.geom_xmat[g].reshape(3, 3)[:, 2]
    assert n[2] == pytest.approx(np.cos(incline))
    top = d.geom_xpos[g] + n * m.geom_size[g, 2]
    assert float(n @ (pos - top)) == pytest.approx(robot.foot_radius)   # planner surface offset
    assert sc.robot_map.qpos_adr == 0 and m.nq == robot.nq + 7
    q, v = next(_states(robot, 1, seed=11))
    sc.set_state(d, q, v)
    q2, v2 = sc.get_state(d)
    assert np.allclose(q2, q, atol=1e-12) and np.allclose(v2, v, atol=1e-12)
    with pytest.raises(ValueError):
        sc.set_state(d, q[:-1])
    with pytest.raises(ValueError):
        sc.add_prop("crate")


def test_meshes_converted_and_oriented(robot):
    import coal

    mp = meshes.ensure_meshes(robot.urdf_path)
    uris = meshes.urdf_visual_mesh_filenames(robot.urdf_path)
    assert set(mp) == set(uris) and len(uris) == 20
    assert all(p.is_file() and p.stat().st_size > 0 for p in mp.values())
    # orientation: the converted arm link matches coal's (Pinocchio's) reading of the .dae
    uri = next(u for u in uris if u.endswith("/arm.dae"))
    asset = meshes.ensure_mesh_assets(robot.urdf_path)[uri]
    bvh = coal.MeshLoader().load(str(meshes.resolve_mesh_uri(uri)), np.ones(3))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        V = np.asarray(bvh.vertices()).reshape(-1, 3)
    assert np.allclose(asset.bounds, [V.min(axis=0), V.max(axis=0)], atol=1e-5)
    assert sum(a.faces for a in meshes.ensure_mesh_assets(robot.urdf_path).values()) < 150_000


def test_mesh_failure_falls_back(tmp_path):
    bad = tmp_path / "broken.dae"
    bad.write_text("this is not collada")
    urdf = tmp_path / "r.urdf"
    urdf.write_text(f"""<robot name="r"><link name="a"><visual><geometry>
        <mesh filename="{bad}"/></geometry></visual></link>
        <link name="b"><visual><geometry><mesh filename="package://nope/x.dae"/></geometry></visual></link>
        </robot>""")
    with pytest.warns(RuntimeWarning, match="no visual mesh"):
        out = meshes.ensure_meshes(urdf, root=tmp_path / "cache")
    assert out == {}
