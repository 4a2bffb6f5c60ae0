"""The robot as a MuJoCo model, built with `mujoco.MjSpec` directly from the Pinocchio model.

Structure (so that MuJoCo and Pinocchio describe the *same* multibody system):
- one MuJoCo body per Pinocchio joint, body frame = joint frame (`model.jointPlacements`), named after the
  URDF link the joint moves (`base`, `LF_HIP`, ...); fixed URDF links are already merged by Pinocchio;
- body inertia = `model.inertias[j]` exactly (mass [kg], centre of mass [m] in the joint frame, full 3x3
  rotational inertia at the CoM [kg m^2]); `compiler.inertiafromgeom` is off, so geoms carry no mass;
- a free joint on the base (named like Pinocchio's root joint) and one hinge (or slide) joint per
  Pinocchio joint, created in Pinocchio's order: `qpos[7:] == q[7:]`, `qvel[6:] == v[6:]`
  (free-flyer conventions differ, see `roloma_sim.pin_mujoco`);
- joint armature = `robot.armature`, no damping / friction loss, ranges from the Pinocchio model
  (`compiler.degree = False`, radians everywhere);
- one torque motor per joint, same order, gear 1, `ctrlrange = +-robot.tau_max` [N m];
- sites named like the Pinocchio frames at the feet and the end effector (group 4);
- contact: a sphere of radius `robot.foot_radius` centred on each foot *frame* (the planner's contact
  point; the scene's floor is lowered by that radius). Other collision geoms are the URDF's collision
  primitives (boxes, cylinders, spheres from `pin.buildGeomFromUrdf(..., COLLISION)`); the URDF foot
  spheres (offset from the foot frame) are replaced by the centred ones. The arm's *mesh* collisions are
  replaced by one primitive each fitted to the mesh's axis-aligned bounding box in its own frame: a
  capsule along the longest side (radius = half the larger of the other two sides) when the box is
  elongated, else the box itself. All robot collision geoms are in group 3;
- visual meshes from `roloma_sim.meshes` (group 2, contype = conaffinity = 0, no mass);
- self-collisions are excluded by contact bits: robot geoms have contype = 1, conaffinity = 0, so two
  robot geoms never collide, while environment geoms (`ENV_CONTYPE`, `ENV_CONAFFINITY` = 1, 1) collide
  with the robot and with each other.
"""
from __future__ import annotations

import os

if "MUJOCO_GL" not in os.environ:  # before the first `import mujoco`, which fixes the GL backend
    import ctypes.util

    os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "osmesa"

import warnings
import xml.etree.ElementTree as ET
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from roloma_sim.pin_mujoco import quat_wxyz_from_matrix
from roloma_sim.settings import load_sim_settings

# ---- conventions shared with scene.py ---------------------------------------------------------------
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0     # robot geoms: collide with the environment only
ENV_CONTYPE, ENV_CONAFFINITY = 1, 1         # environment geoms: collide with the robot and each other
VISUAL_GROUP, COLLISION_GROUP, SITE_GROUP = 2, 3, 4


def sim_config(config: dict | str = "sim") -> dict:
    """The simulator configuration: config/sim.yaml (a name, a path or a loaded dict) checked against its
    schema (`roloma_sim.settings.SimSettings`: every key present, none unknown), as a dict."""
    return dataclasses.asdict(load_sim_settings(config))


def _rpy_xyz(elem: ET.Element | None) -> pin.SE3:
    if elem is None:
        return pin.SE3.Identity()
    xyz = np.array([float(x) for x in elem.get("xyz", "0 0 0").split()])
    rpy = np.array([float(x) for x in elem.get("rpy", "0 0 0").split()])
    return pin.SE3(pin.utils.rpyToMatrix(*rpy), xyz)


# ---- geometry extracted once per URDF ----------------------------------------------------------------
@dataclass(frozen=True)
class _Prim:
    """A collision or visual primitive in a Pinocchio joint frame (MuJoCo size convention)."""

    name: str
    joint: int
    kind: str                      # "box" | "cylinder" | "sphere" | "capsule"
    size: tuple[float, ...]        # MuJoCo half sizes
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]   # wxyz
    frame: str                     # URDF link


@dataclass(frozen=True)
class _Visual:
    """A URDF `<visual>`: mesh filename (or primitive) with its placement in a Pinocchio joint frame."""

    link: str
    joint: int
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float]
    mesh: str | None
    scale: tuple[float, float, float]
    prim: _Prim | None
    rgba: tuple[float, float, float, float]


def _fit_primitive(V: np.ndarray, placement: pin.SE3) -> tuple[str, tuple, np.ndarray, np.ndarray]:
    """Capsule (elongated) or box fitted to the AABB of vertices V (mesh frame) -> (kind, size, pos, R)."""
    lo, hi = V.min(axis=0), V.max(axis=0)
    c, e = 0.5 * (lo + hi), hi - lo
    k = int(np.argmax(e))
    others = [i for i in range(3) if i != k]
    r = 0.5 * float(max(e[others]))
    if e[k] > 2.4 * r:                               # elongated: capsule along axis k
        R_axis = np.eye(3)[:, [others[0], others[1], k]]
        if np.linalg.det(R_axis) < 0:
            R_axis[:, 0] *= -1
        size = (r, 0.5 * float(e[k]) - r)
        R_loc = R_axis
        kind = "capsule"
    else:
        size = tuple(float(x) for x in 0.5 * e)
        R_loc = np.eye(3)
        kind = "box"
    pos = placement.rotation @ c + placement.translation
    return kind, size, pos, placement.rotation @ R_loc


_PRIM_CACHE: dict[tuple, tuple[pin.Model, tuple[_Prim, ...]]] = {}   # keeps the model alive (id key)


def _collision_primitives(robot) -> tuple[_Prim, ...]:
    """The URDF collision geometries as MuJoCo primitives (cached per URDF and model)."""
    key = (str(robot.urdf_path), id(robot.model), tuple(robot.foot_frames))
    if key in _PRIM_CACHE:
        return _PRIM_CACHE[key][1]
    import coal

    model = robot.model
    skip_frames = set(robot.foot_frames)
    dirs = [str(p) for p in Path(robot.urdf_path).resolve().parents]
    gm = pin.buildGeomFromUrdf(model, str(robot.urdf_path), pin.GeometryType.COLLISION, package_dirs=dirs)
    prims = []
    for g in gm.geometryObjects:
        frame = model.frames[g.parentFrame].name if g.parentFrame < len(model.frames) else ""
        if frame in skip_frames:
            continue
        geo, M = g.geometry, g.placement
        R, p = M.rotation, M.translation
        if isinstance(geo, coal.Box):
            kind, size = "box", tuple(float(x) for x in geo.halfSide)
        elif isinstance(geo, coal.Cylinder):
            kind, size = "cylinder", (float(geo.radius), float(geo.halfLength))
        elif isinstance(geo, coal.Capsule):
            kind, size = "capsule", (float(geo.radius), float(geo.halfLength))
        elif isinstance(geo, coal.Sphere):
            kind, size = "sphere", (float(geo.radius),)
        elif isinstance(geo, coal.BVHModelBase):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", DeprecationWarning)
                V = np.asarray(geo.vertices(), dtype=float).reshape(-1, 3)
            if len(V) == 0:
                continue
            kind, size, p, R = _fit_primitive(V, M)   # coal applies meshScale when loading
        else:
            warnings.warn(f"roloma_sim.model: collision geometry {g.name} ({type(geo).__name__}) ignored",
                          RuntimeWarning)
            continue
        prims.append(_Prim(g.name, int(g.parentJoint), kind, tuple(size), tuple(p), tuple(quat_wxyz_from_matrix(R)), frame))
    _PRIM_CACHE[key] = (model, tuple(prims))
    return _PRIM_CACHE[key][1]


def _urdf_materials(root: ET.Element) -> dict[str, tuple[float, ...]]:
    out = {}
    for mat in root.findall("material"):
        col = mat.find("color")
        if mat.get("name") and col is not None and col.get("rgba"):
            out[mat.get("name")] = tuple(float(x) for x in col.get("rgba").split())
    return out


def _urdf_visuals(urdf_path: Path, model: pin.Model) -> list[_Visual]:
    """The URDF's `<visual>` elements placed in Pinocchio joint frames."""
    root = ET.parse(str(urdf_path)).getroot()
    materials = _urdf_materials(root)
    visuals = []
    for link in root.findall("link"):
        name = link.get("name")
        if not model.existFrame(name, pin.FrameType.BODY):
            continue
        fr = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
        for k, vis in enumerate(link.findall("visual")):
            M = fr.placement * _rpy_xyz(vis.find("origin"))
            rgba = (0.7, 0.7, 0.7, 1.0)
            mat = vis.find("material")
            if mat is not None:
                col = mat.find("color")
                if col is not None and col.get("rgba"):
                    rgba = tuple(float(x) for x in col.get("rgba").split())
                elif mat.get("name") in materials:
                    rgba = materials[mat.get("name")]
            geom = vis.find("geometry")
            if geom is None or len(geom) == 0:
                continue
            g = geom[0]
            pos, quat = tuple(M.translation), tuple(quat_wxyz_from_matrix(M.rotation))
            if g.tag == "mesh":
                scale = tuple(float(x) for x in g.get("scale", "1 1 1").split())
                visuals.append(_Visual(name, fr.parentJoint, pos, quat, g.get("filename"), scale, None, rgba))
                continue
            if g.tag == "box":
                kind, size = "box", tuple(0.5 * float(x) for x in g.get("size").split())
            elif g.tag == "cylinder":
                kind, size = "cylinder", (float(g.get("radius")), 0.5 * float(g.get("length")))
            elif g.tag == "sphere":
                kind, size = "sphere", (float(g.get("radius")),)
            else:
                continue
            prim = _Prim(f"{name}_visual_{k}", fr.parentJoint, kind, size, pos, quat, name)
            visuals.append(_Visual(name, fr.parentJoint, pos, quat, None, (1.0, 1.0, 1.0), prim, rgba))
    return visuals


_GEOM_TYPES = {"box": mujoco.mjtGeom.mjGEOM_BOX, "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
               "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE}


def _joint_axis(jmodel) -> tuple[str, np.ndarray]:
    """('hinge'|'slide', unit axis in the joint frame) of a 1-dof Pinocchio joint."""
    short = jmodel.shortname()
    for prefix, kind in (("JointModelR", "hinge"), ("JointModelP", "slide")):
        if short in (prefix + "X", prefix + "Y", prefix + "Z"):
            return kind, np.eye(3)["XYZ".index(short[-1])]
    if short in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned"):
        axis = np.asarray(jmodel.extract().axis, dtype=float)
        return ("hinge" if "Revolute" in short else "slide"), axis / np.linalg.norm(axis)
    raise NotImplementedError(f"Pinocchio joint type {short} has no MuJoCo equivalent with the same qpos "
                              "layout (supported: free flyer root, revolute / prismatic 1-dof joints)")


def body_name(model: pin.Model, joint_id: int) -> str:
    """Name of the MuJoCo body of Pinocchio joint `joint_id`: the URDF link it moves."""
    for f in model.frames:
        if f.type == pin.FrameType.BODY and f.parentJoint == joint_id and f.placement.isIdentity(1e-12):
            return f.name
    return model.names[joint_id]


def configure_compiler(spec: mujoco.MjSpec) -> None:
    """Compiler settings the robot relies on: radians, explicit inertias, no mass from geoms."""
    spec.compiler.degree = False
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.compiler.autolimits = True
    spec.compiler.balanceinertia = False
    spec.compiler.boundmass = 0.0
    spec.compiler.boundinertia = 0.0
    spec.compiler.fusestatic = False
    spec.compiler.alignfree = False


def apply_contact_params(geom, contact: dict, mu: float) -> None:
    """Set friction (sliding `mu`, torsional, rolling), solref, solimp, condim, margin on a spec geom
    (`contact`: config/sim.yaml `contact`, every key present)."""
    geom.friction = [float(mu), float(contact["torsional_friction"]), float(contact["rolling_friction"])]
    geom.solref = [float(x) for x in contact["solref"]]
    geom.solimp = [float(x) for x in contact["solimp"]]
    geom.condim = int(contact["condim"])
    geom.margin = float(contact["margin"])


def build_robot_spec(robot=None, spec: mujoco.MjSpec | None = None, *, config: dict | str = "sim",
                     visual: bool | None = None, collision: bool = True) -> mujoco.MjSpec:
    """Add the robot to `spec` (a new MjSpec if None) and return the spec.

    robot: `roloma_planner.model.robot.RobotDescription` (default `load_robot()`).
    config: sim config (name, path or dict; checked against its schema) for contacts and `meshes`.
    visual: add the URDF visual meshes (default `meshes.visual` of the config, else True).
    collision: add the collision primitives (foot spheres are always added).
    The spec's compiler is set to radians and explicit inertias (`configure_compiler`).
    """
    if robot is None:
        from roloma_planner.model.robot import load_robot

        robot = load_robot()
    cfg = sim_config(config)
    contact = cfg["contact"]
    if visual is None:
        visual = cfg["meshes"]["visual"]
    if spec is None:
        spec = mujoco.MjSpec()
        spec.modelname = "roloma_robot"
    configure_compiler(spec)
    _check_joint_layout(robot)
    bodies = _add_bodies(spec, robot.model)
    _add_motors(spec, robot)
    _add_frame_sites(robot, bodies)
    _add_collision_geoms(robot, bodies, contact, collision)
    if visual:
        add_visuals(spec, robot, bodies, max_faces=cfg["meshes"]["max_faces"])
    return spec


def _check_joint_layout(robot) -> None:
    """Refuse a model without a free-flyer root or whose actuated joints are not Pinocchio joints 2, 3, ..."""
    model = robot.model
    if model.joints[1].shortname() != "JointModelFreeFlyer":
        raise ValueError("roloma_sim expects a Pinocchio model with a free-flyer root joint")
    for i, name in enumerate(robot.joint_names):
        if model.getJointId(name) != i + 2:
            raise ValueError(f"joint order mismatch: {name} is not Pinocchio joint {i + 2}")


def _add_bodies(spec: mujoco.MjSpec, model: pin.Model) -> dict[int, mujoco.MjsBody]:
    """One body per Pinocchio joint (body frame = joint frame, in Pinocchio's order) with its inertia and
    joint (free joint on the base). Returns Pinocchio joint id -> body (0: the world body)."""
    bodies: dict[int, mujoco.MjsBody] = {0: spec.worldbody}
    for j in range(1, model.njoints):
        M = model.jointPlacements[j]
        b = bodies[model.parents[j]].add_body()
        b.name = body_name(model, j)
        b.pos = M.translation.copy()
        b.quat = quat_wxyz_from_matrix(M.rotation)
        _set_inertia(b, model.inertias[j])
        if j == 1:
            fj = b.add_freejoint()
            fj.name = model.names[1]
        else:
            _add_joint(b, model, j)
        bodies[j] = b
    return bodies


def _set_inertia(b: mujoco.MjsBody, I: pin.Inertia) -> None:
    """Explicit body inertia from Pinocchio: mass [kg], CoM [m] and rotational inertia at the CoM [kg m^2],
    both in the joint (= body) frame."""
    b.explicitinertial = True
    b.mass = float(I.mass)
    b.ipos = np.asarray(I.lever, dtype=float).copy()
    Ic = np.asarray(I.inertia, dtype=float)
    b.fullinertia = [Ic[0, 0], Ic[1, 1], Ic[2, 2], Ic[0, 1], Ic[0, 2], Ic[1, 2]]


def _add_joint(b: mujoco.MjsBody, model: pin.Model, j: int) -> None:
    """The hinge / slide joint of 1-dof Pinocchio joint `j` on body `b`: axis in the joint frame, armature
    from the model, no damping or friction loss, range [rad or m] when the model's limits are finite."""
    kind, axis = _joint_axis(model.joints[j])
    jt = b.add_joint()
    jt.name = model.names[j]
    jt.type = mujoco.mjtJoint.mjJNT_HINGE if kind == "hinge" else mujoco.mjtJoint.mjJNT_SLIDE
    jt.axis = axis
    jt.pos = [0.0, 0.0, 0.0]
    iv = model.joints[j].idx_v
    jt.armature = float(model.armature[iv])
    jt.damping = [0.0, 0.0, 0.0]
    jt.frictionloss = 0.0
    iq = model.joints[j].idx_q
    lo, hi = float(model.lowerPositionLimit[iq]), float(model.upperPositionLimit[iq])
    if np.isfinite(lo) and np.isfinite(hi) and hi > lo and max(abs(lo), abs(hi)) < 1e10:
        jt.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        jt.range = [lo, hi]
    else:
        jt.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _add_motors(spec: mujoco.MjSpec, robot) -> None:
    """One torque motor per actuated joint, in joint order, gear 1, ctrlrange +-robot.tau_max [N m]."""
    for i, name in enumerate(robot.joint_names):
        a = spec.add_actuator()
        a.name = name
        a.trntype = mujoco.mjtTrn.mjTRN_JOINT
        a.target = name
        a.set_to_motor()
        a.gear = [1.0, 0, 0, 0, 0, 0]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = [-float(robot.tau_max[i]), float(robot.tau_max[i])]


def _add_frame_sites(robot, bodies: dict[int, mujoco.MjsBody]) -> None:
    """Sites named like the foot and end-effector frames, placed at those frames (site group)."""
    model = robot.model
    for fname in (*robot.foot_frames, robot.ee_frame):
        fr = model.frames[robot.frame_id(fname)]
        s = bodies[fr.parentJoint].add_site()
        s.name = fname
        s.pos = fr.placement.translation.copy()
        s.quat = quat_wxyz_from_matrix(fr.placement.rotation)
        s.size = [0.01, 0.01, 0.01]
        s.group = SITE_GROUP
        s.rgba = [1.0, 0.2, 0.2, 1.0]


def _add_collision_geoms(robot, bodies: dict[int, mujoco.MjsBody], contact: dict, collision: bool) -> None:
    """The foot contact spheres (radius robot.foot_radius [m], centred on each foot frame) and, if
    `collision`, the URDF collision primitives, all with the robot's contact bits and parameters."""
    model = robot.model
    for fname in robot.foot_frames:
        fr = model.frames[robot.frame_id(fname)]
        g = bodies[fr.parentJoint].add_geom()
        g.name = f"{fname}_contact"
        g.type = mujoco.mjtGeom.mjGEOM_SPHERE
        g.size = [float(robot.foot_radius), 0, 0]
        g.pos = fr.placement.translation.copy()
        _robot_collision_flags(g, contact, robot.mu)
    if collision:
        for p in _collision_primitives(robot):
            g = bodies[p.joint].add_geom()
            g.name = f"{p.name}_collision"
            g.type = _GEOM_TYPES[p.kind]
            g.size = list(p.size) + [0.0] * (3 - len(p.size))
            g.pos, g.quat = list(p.pos), list(p.quat)
            _robot_collision_flags(g, contact, robot.mu)


def _robot_collision_flags(g, contact: dict, mu: float) -> None:
    g.contype, g.conaffinity = ROBOT_CONTYPE, ROBOT_CONAFFINITY
    g.group = COLLISION_GROUP
    g.rgba = [0.8, 0.3, 0.3, 0.5]
    g.mass = 0.0
    apply_contact_params(g, contact, mu)


def add_visuals(spec: mujoco.MjSpec, robot, bodies: dict[int, mujoco.MjsBody], max_faces: int | None = None) -> int:
    """Add the URDF visual geoms (converted meshes, primitives) to `bodies` (Pinocchio joint -> body).

    max_faces: decimation budget per mesh (default config/sim.yaml). Returns the number of visual geoms
    added. Missing meshes are skipped (warned by roloma_sim.meshes).
    """
    from roloma_sim import meshes

    assets = meshes.ensure_mesh_assets(robot.urdf_path, max_faces=max_faces)
    mesh_names: dict[tuple[str, tuple], list[tuple[str, tuple]]] = {}
    existing = {m.name for m in spec.meshes}
    n = 0
    for k, vis in enumerate(_urdf_visuals(robot.urdf_path, robot.model)):
        body = bodies[vis.joint]
        if vis.prim is not None:
            g = body.add_geom()
            g.name = vis.prim.name
            g.type = _GEOM_TYPES[vis.prim.kind]
            g.size = list(vis.prim.size) + [0.0] * (3 - len(vis.prim.size))
            g.pos, g.quat = list(vis.pos), list(vis.quat)
            _visual_flags(g, vis.rgba)
            n += 1
            continue
        asset = assets.get(vis.mesh)
        if asset is None:
            continue
        key = (vis.mesh, vis.scale)
        if key not in mesh_names:
            stem = Path(asset.source).stem
            names = []
            for i, part in enumerate(asset.parts):
                mname = f"{stem}_{i}" if vis.scale == (1.0, 1.0, 1.0) else f"{stem}_{i}_s{len(mesh_names)}"
                if mname not in existing:
                    m = spec.add_mesh()
                    m.name = mname
                    m.file = str(part.path)
                    m.scale = list(vis.scale)
                    m.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
                    existing.add(mname)
                names.append((mname, part.rgba))
            mesh_names[key] = names
        for i, (mname, rgba) in enumerate(mesh_names[key]):
            g = body.add_geom()
            g.name = f"{vis.link}_visual_{k}_{i}"
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = mname
            g.pos, g.quat = list(vis.pos), list(vis.quat)
            _visual_flags(g, rgba)
            n += 1
    return n


def _visual_flags(g, rgba) -> None:
    g.contype, g.conaffinity = 0, 0
    g.group = VISUAL_GROUP
    g.mass = 0.0
    g.rgba = list(rgba)


# ---- finding the robot in a compiled model ----------------------------------------------------------------
@dataclass(frozen=True)
class RobotMap:
    """Where the robot lives in a compiled MjModel (it may share the model with props).

    qpos[qpos_adr : qpos_adr + nq] is the robot's qpos (25), qvel[dof_adr : dof_adr + nv] its qvel (24),
    `actuators` the actuator ids in joint order, `sites` the site ids by Pinocchio frame name,
    `bodies` the body ids by Pinocchio joint id (1 = base).
    """

    qpos_adr: int
    dof_adr: int
    nq: int
    nv: int
    actuators: np.ndarray
    sites: dict[str, int]
    bodies: dict[int, int]

    @property
    def qpos_slice(self) -> slice:
        return slice(self.qpos_adr, self.qpos_adr + self.nq)

    @property
    def qvel_slice(self) -> slice:
        return slice(self.dof_adr, self.dof_adr + self.nv)


def robot_map(mjmodel: mujoco.MjModel, robot) -> RobotMap:
    """Locate the robot's joints, actuators, sites and bodies in `mjmodel`; checks the layout."""
    pm = robot.model
    root = mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_JOINT, pm.names[1])
    if root < 0:
        raise ValueError(f"no free joint '{pm.names[1]}' in the MuJoCo model")
    qa, da = int(mjmodel.jnt_qposadr[root]), int(mjmodel.jnt_dofadr[root])
    for j in range(2, pm.njoints):
        jid = mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_JOINT, pm.names[j])
        if jid < 0 or mjmodel.jnt_qposadr[jid] != qa + pm.joints[j].idx_q or \
                mjmodel.jnt_dofadr[jid] != da + pm.joints[j].idx_v:
            raise ValueError(f"MuJoCo joint '{pm.names[j]}' is missing or not at Pinocchio's position")
    acts = np.array([mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in robot.joint_names])
    if (acts < 0).any():
        raise ValueError("robot actuators missing from the MuJoCo model")
    sites = {f: mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_SITE, f) for f in (*robot.foot_frames, robot.ee_frame)}
    bodies = {j: int(mjmodel.jnt_bodyid[mujoco.mj_name2id(mjmodel, mujoco.mjtObj.mjOBJ_JOINT, pm.names[j])])
              for j in range(1, pm.njoints)}
    return RobotMap(qa, da, pm.nq, pm.nv, acts, sites, bodies)
