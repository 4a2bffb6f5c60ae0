"""A MuJoCo scene: the robot, a floor, lights, and environment props, held as an `mujoco.MjSpec`.

Heights: the planner's ground is z = 0 through the foot *frames*; the MuJoCo foot spheres (radius
`robot.foot_radius`) are centred on those frames, so every contact surface is built `foot_radius` below
(along its normal) the surface the planner sees. `add_floor` and `add_ramp` take *planner* surfaces and
apply that offset themselves.

Contacts: robot geoms have contype 1 / conaffinity 0 (no self-collisions); environment geoms made by
`env_geom` have contype 1 / conaffinity 1 (they touch the robot and each other).

Props: the task props are MJCF files (`models/props/`, loaded by `roloma_sim.props`) attached with
`attach_prop`; `add_prop(name, build, ...)` adds a body filled by a `build(scene, body)` function (geoms via
`scene.env_geom`, joints, an explicit inertia via `scene.set_inertia`: the compiler does not infer inertia
from geoms in roloma models).
"""
from __future__ import annotations

import os

if "MUJOCO_GL" not in os.environ:  # before the first `import mujoco`, which fixes the GL backend
    import ctypes.util

    os.environ["MUJOCO_GL"] = "egl" if ctypes.util.find_library("EGL") else "osmesa"

import contextlib
import dataclasses
import ctypes
import shutil
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from roloma_planner.model.geometry import rot_z
from roloma_sim import pin_mujoco as convert
from roloma_sim.model import (ENV_CONAFFINITY, ENV_CONTYPE, RobotMap, apply_contact_params, build_robot_spec,
                    robot_map)
from roloma_sim.settings import load_sim_settings

WALKABLE_SUFFIXES = ("_ramp", "_landing")    # box geoms named so are terrain: their top faces are walkable


def terrain_of(model: mujoco.MjModel, data: mujoco.MjData, surface_offset: float):
    """The planner's terrain (`roloma_planner.model.terrain.Terrain`) of a compiled scene (after `mj_forward`): the
    ground, and a patch per box geom whose name ends in WALKABLE_SUFFIXES, its top face raised by `surface_offset`
    (the foot radius) along its normal (the surface the foot centres stand on)."""
    from roloma_planner.model.terrain import Patch, Terrain

    patches = []
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or ""
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_BOX or not name.endswith(WALKABLE_SUFFIXES):
            continue
        R = data.geom_xmat[g].reshape(3, 3).copy()
        size = model.geom_size[g]
        n = R[:, 2]
        patches.append(Patch(name, data.geom_xpos[g] + (size[2] + surface_offset) * n, R,
                             (float(size[0]), float(size[1]))))
    return Terrain(tuple(patches))


_ENUMS = {
    "integrator": {"euler": mujoco.mjtIntegrator.mjINT_EULER, "rk4": mujoco.mjtIntegrator.mjINT_RK4,
                   "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
                   "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST},
    "solver": {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG,
               "pgs": mujoco.mjtSolver.mjSOL_PGS},
    "cone": {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL},
}


def _enum(kind: str, value: str):
    try:
        return _ENUMS[kind][str(value).lower()]
    except KeyError:
        raise ValueError(f"sim config: {kind} '{value}' unknown; choose one of {sorted(_ENUMS[kind])}") from None


@contextlib.contextmanager
def _xml_precision(digits: int):
    """Temporarily raise MuJoCo's XML writer precision (default 6 digits) via its private C hook;
    a no-op (6 digits, ~1e-6 relative) if the symbol is not available."""
    lib = None
    try:
        so = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
        lib = ctypes.CDLL(str(so[0])) if so else None
        get, set_ = lib._mjPRIVATE__get_xml_precision, lib._mjPRIVATE__set_xml_precision
        get.restype, set_.argtypes = ctypes.c_int, [ctypes.c_int]
        old = int(get())
    except (OSError, AttributeError, IndexError, TypeError):
        lib = None
    if lib is None:
        yield
        return
    set_(int(digits))
    try:
        yield
    finally:
        set_(old)


def _rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class Scene:
    """The robot plus environment as an editable MjSpec; `compile()` gives (MjModel, MjData).

    robot: RobotDescription (default `load_robot()`); config: sim config name, path or dict
    (default config/sim.yaml); floor: add the ground plane; visual: add visual meshes (default from config).
    After `compile()`: `self.model`, `self.data`, `self.robot_map` (robot's qpos/qvel slices, actuator
    and site ids).
    """

    def __init__(self, robot=None, config: dict | str = "sim", *, floor: bool = True,
                 visual: bool | None = None, collision: bool = True):
        if robot is None:
            from roloma_planner.model.robot import load_robot

            robot = load_robot()
        self.robot = robot
        self.settings = load_sim_settings(config)
        self.config = dataclasses.asdict(self.settings)       # the same, as a dict
        self.contact = dict(self.config["contact"])
        self.spec = mujoco.MjSpec()
        self.spec.modelname = "roloma_scene"
        self._configure_options()
        self._configure_visual()
        build_robot_spec(robot, self.spec, config=self.config, visual=visual, collision=collision)
        self.props: dict[str, mujoco.MjsBody] = {}
        self.model: mujoco.MjModel | None = None
        self.data: mujoco.MjData | None = None
        self.robot_map: RobotMap | None = None
        if floor:
            self.add_floor()

    # ---- setup ------------------------------------------------------------------------------------------
    def _configure_options(self) -> None:
        ph = self.settings.physics
        o = self.spec.option
        o.timestep = ph.timestep
        o.integrator = _enum("integrator", ph.integrator)
        o.solver = _enum("solver", ph.solver)
        o.cone = _enum("cone", ph.cone)
        for key in ("iterations", "ls_iterations", "noslip_iterations", "tolerance", "impratio", "noslip_tolerance"):
            setattr(o, key, getattr(ph, key))
        o.gravity = list(ph.gravity)

    def _configure_visual(self) -> None:
        rc, fl = self.settings.render, self.settings.floor
        v = self.spec.visual
        v.global_.offwidth = max(rc.width, 1280)
        v.global_.offheight = max(rc.height, 960)
        v.global_.fovy = rc.fovy
        v.quality.shadowsize = rc.shadow_size
        v.map.shadowclip = rc.shadow_clip   # < 2 shows shadow acne on the floor
        v.headlight.ambient = [0.3, 0.3, 0.3]
        v.headlight.diffuse = [0.5, 0.5, 0.5]
        v.headlight.specular = [0.1, 0.1, 0.1]
        v.map.znear = 0.01
        v.map.zfar = 60.0
        s = self.spec
        if rc.skybox:
            t = s.add_texture()
            t.name = "skybox"
            t.type = mujoco.mjtTexture.mjTEXTURE_SKYBOX
            t.builtin = mujoco.mjtBuiltin.mjBUILTIN_GRADIENT
            t.rgb1, t.rgb2 = [0.55, 0.7, 0.9], [0.1, 0.12, 0.18]
            t.width, t.height = 256, 1536
        chk = fl.checker
        t = s.add_texture()
        t.name = "floor_checker"
        t.type = mujoco.mjtTexture.mjTEXTURE_2D
        t.builtin = mujoco.mjtBuiltin.mjBUILTIN_CHECKER
        t.rgb1, t.rgb2 = list(chk[:3]), list(chk[3:6])
        t.mark = mujoco.mjtMark.mjMARK_EDGE
        t.markrgb = [0.25, 0.28, 0.3]
        t.width, t.height = 300, 300
        m = s.add_material()
        m.name = "floor_material"
        tex = [""] * int(mujoco.mjtTextureRole.mjNTEXROLE)
        tex[int(mujoco.mjtTextureRole.mjTEXROLE_RGB)] = "floor_checker"
        m.textures = tex
        m.texuniform = True
        m.texrepeat = [fl.texrepeat] * 2
        m.reflectance = fl.reflectance
        m = s.add_material()
        m.name = "ramp_material"
        m.rgba = [0.62, 0.55, 0.45, 1.0]
        lt = s.worldbody.add_light()
        lt.name = "sun"
        lt.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        lt.pos = [0.0, 0.0, 5.0]
        lt.dir = [0.15, 0.1, -1.0]
        lt.diffuse = [0.6, 0.6, 0.6]
        lt.specular = [0.2, 0.2, 0.2]
        lt.castshadow = True
        lt2 = s.worldbody.add_light()
        lt2.name = "fill"
        lt2.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
        lt2.pos = [0.0, 0.0, 5.0]
        lt2.dir = [-0.4, -0.3, -1.0]
        lt2.diffuse = [0.25, 0.25, 0.25]
        lt2.specular = [0.0, 0.0, 0.0]
        lt2.castshadow = False

    # ---- environment ------------------------------------------------------------------------------------
    @property
    def surface_offset(self) -> float:
        """[m] MuJoCo contact surfaces lie this far below (along the normal) the planner's surfaces."""
        return float(self.robot.foot_radius)

    def env_geom(self, body: mujoco.MjsBody | None = None, *, name: str = "", type: str = "box",
                 size: Sequence[float] = (0.1, 0.1, 0.1), pos: Sequence[float] = (0, 0, 0),
                 quat: Sequence[float] = (1, 0, 0, 0), rgba: Sequence[float] | None = None,
                 material: str | None = None, friction: float | None = None) -> mujoco.MjsGeom:
        """Add an environment collision geom (contype/conaffinity 1/1, sim contact params, friction
        `friction` or robot.mu) to `body` (default the world body). Sizes are MuJoCo half sizes [m],
        pos/quat (wxyz) in the body frame."""
        gtype = {"box": mujoco.mjtGeom.mjGEOM_BOX, "plane": mujoco.mjtGeom.mjGEOM_PLANE,
                 "sphere": mujoco.mjtGeom.mjGEOM_SPHERE, "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
                 "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER, "ellipsoid": mujoco.mjtGeom.mjGEOM_ELLIPSOID}
        if type not in gtype:
            raise ValueError(f"env_geom type '{type}' unknown; choose one of {sorted(gtype)}")
        body = body if body is not None else self.spec.worldbody
        g = body.add_geom()
        if name:
            g.name = name
        g.type = gtype[type]
        g.size = list(size) + [0.0] * (3 - len(size))
        g.pos, g.quat = list(pos), list(quat)
        g.contype, g.conaffinity = ENV_CONTYPE, ENV_CONAFFINITY
        g.group = 0
        if rgba is not None:
            g.rgba = list(rgba)
        if material:
            g.material = material
        apply_contact_params(g, self.contact, self.robot.mu if friction is None else friction)
        return g

    def add_floor(self, height: float = 0.0, friction: float | None = None, name: str = "floor") -> mujoco.MjsGeom:
        """Ground plane for the planner surface z = `height` [m] (geometry at height - foot_radius)."""
        size = self.settings.floor.size
        return self.env_geom(name=name, type="plane", size=[float(size[0]), float(size[1]), 0.05],
                             pos=[0.0, 0.0, height - self.surface_offset], material="floor_material",
                             friction=friction)

    def add_ramp(self, name: str, pos: Sequence[float], incline: float, size: Sequence[float] = (2.0, 1.0),
                 yaw: float = 0.0, thickness: float = 0.05, friction: float | None = None,
                 rgba: Sequence[float] | None = None) -> mujoco.MjsGeom:
        """An inclined plate (box). The *planner* surface is the rectangle of `size` = (length, width) [m]
        centred at `pos` (world, m), rising by `incline` [rad] along its length, whose direction is
        `yaw` [rad] about world z. The box is offset by foot_radius along the surface normal. A name ending in
        `_ramp` makes it terrain (`terrain_of`)."""
        R = rot_z(yaw) @ _rot_y(-incline)
        n = R[:, 2]
        t = float(thickness)
        centre = np.asarray(pos, dtype=float) - (self.surface_offset + 0.5 * t) * n
        return self.env_geom(name=name, type="box", size=[0.5 * size[0], 0.5 * size[1], 0.5 * t],
                             pos=centre, quat=convert.quat_wxyz_from_matrix(R), material=None if rgba else "ramp_material",
                             rgba=rgba, friction=friction)

    def add_prop(self, name: str, build: Callable[["Scene", mujoco.MjsBody], object] | None = None, *,
                 pos: Sequence[float] = (0.0, 0.0, 0.0), quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0),
                 parent: mujoco.MjsBody | None = None) -> mujoco.MjsBody:
        """Add a named prop body at pos [m] / quat (wxyz) in `parent` (default world) and call
        `build(scene, body)` to fill it (geoms via `env_geom`, joints, `set_inertia` for moving props).
        Returns the body; props are listed in `self.props`."""
        if name in self.props or any(b.name == name for b in self.spec.bodies):
            raise ValueError(f"a body named '{name}' already exists in the scene")
        body = (parent if parent is not None else self.spec.worldbody).add_body()
        body.name = name
        body.pos, body.quat = list(pos), list(quat)
        if build is not None:
            build(self, body)
        self.props[name] = body
        return body

    # MjsTendon attributes copied when a prop's tendon is re-created in the scene (see attach_prop)
    _TENDON_ATTRS = ("limited", "range", "width", "rgba", "group", "material", "stiffness", "damping",
                     "frictionloss", "armature", "margin", "springlength", "solref_limit", "solimp_limit",
                     "solref_friction", "solimp_friction", "actfrclimited", "actfrcrange")

    def attach_prop(self, prop: mujoco.MjSpec, pos: Sequence[float] = (0.0, 0.0, 0.0),
                    quat: Sequence[float] = (1.0, 0.0, 0.0, 0.0), *, namespace: str,
                    rename: Callable[[str], str] | None = None) -> mujoco.MjsFrame:
        """Attach a prop's spec (its world body's contents, contact exclusions and site tendons) in a frame at
        pos [m] / quat (wxyz) in the world; names stay as in `prop` (or are mapped by `rename`), its bodies are
        listed in `self.props`. A prop has no assets of its own; its geoms may use the scene's materials.

        `MjSpec.attach` prefixes every attached name (with no prefix MuJoCo warns that the model may not save), so
        the prop is attached under `namespace + "/"` (unique per prop; its default classes keep it) and the names
        and references are set back afterwards. Tendon wraps hold their sites by name and cannot be re-pointed:
        the prop's tendons are taken out before and re-created after."""
        rename = rename or (lambda n: n)
        if prop.materials or prop.textures or prop.meshes:
            raise ValueError(f"prop '{namespace}': a prop file may use the scene's assets, not define its own")
        bodies = [rename(b.name) for b in prop.bodies if b.name != "world"]
        taken = sorted(set(bodies) & ({b.name for b in self.spec.bodies} | set(self.props)))
        if taken:
            raise ValueError(f"bodies named {taken} already exist in the scene")
        tendons = [self._take_tendon(prop, t) for t in list(prop.tendons)]
        frame = self.spec.worldbody.add_frame()
        frame.pos, frame.quat = [float(x) for x in pos], [float(x) for x in quat]
        pre = f"{namespace}/"
        self.spec.attach(prop, frame=frame, prefix=pre)

        def back(n: str, to_prop: bool = True) -> str:
            if not n.startswith(pre):
                return n
            return rename(n[len(pre):]) if to_prop else n[len(pre):]

        for el in (*self.spec.bodies, *self.spec.joints, *self.spec.geoms, *self.spec.sites, *self.spec.frames,
                   *self.spec.excludes):
            if el.name.startswith(pre):
                el.name = back(el.name)
        for ex in self.spec.excludes:
            ex.bodyname1, ex.bodyname2 = back(ex.bodyname1), back(ex.bodyname2)
        for g in self.spec.geoms:
            g.material = back(g.material, to_prop=False)      # the scene's material
        for name, attrs, sites in tendons:
            t = self.spec.add_tendon()
            t.name = rename(name)
            for k, v in attrs.items():
                setattr(t, k, v)
            for s in sites:
                t.wrap_site(rename(s))
        self.props.update({b: self.spec.body(b) for b in bodies})
        return frame

    @classmethod
    def _take_tendon(cls, spec: mujoco.MjSpec, t: mujoco.MjsTendon) -> tuple[str, dict, list[str]]:
        """Remove a site-path tendon from `spec`; returns (name, attributes (copies), wrap site names)."""
        sites = []
        for w in t.path:
            if w.type != mujoco.mjtWrap.mjWRAP_SITE:
                raise ValueError(f"prop tendon '{t.name}': only site paths can be attached, not {w.type}")
            sites.append(w.target.name)
        attrs = {k: getattr(t, k) for k in cls._TENDON_ATTRS}
        attrs = {k: v.copy() if isinstance(v, np.ndarray) else v for k, v in attrs.items()}
        name = t.name
        spec.delete(t)
        return name, attrs, sites

    @staticmethod
    def set_inertia(body: mujoco.MjsBody, mass: float, diaginertia: Sequence[float],
                    ipos: Sequence[float] = (0.0, 0.0, 0.0), iquat: Sequence[float] = (1.0, 0.0, 0.0, 0.0)) -> None:
        """Explicit inertia of a prop body: mass [kg], principal moments [kg m^2] at CoM ipos [m]."""
        body.explicitinertial = True
        body.mass = float(mass)
        body.inertia = [float(x) for x in diaginertia]
        body.ipos, body.iquat = list(ipos), list(iquat)

    # ---- compile / export -------------------------------------------------------------------------------
    def compile(self, q: np.ndarray | None = None) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """Compile the spec; the data is put at `q` (default robot.q_standing) with zero velocity."""
        try:
            self.model = self.spec.compile()
        except ValueError as e:
            raise RuntimeError(f"MuJoCo could not compile the roloma scene: {e}") from e
        self.data = mujoco.MjData(self.model)
        self.robot_map = robot_map(self.model, self.robot)
        self.set_state(self.data, self.robot.q_standing if q is None else q)
        return self.model, self.data

    def to_mjcf(self, path: str | Path, copy_meshes: bool = False) -> Path:
        """Write the scene as MJCF XML (numbers with 17 significant digits, so it reloads exactly).

        Meshes are referenced by absolute path, or copied into `<dir>/meshes/` and referenced relatively
        if `copy_meshes`. Returns the path; load it with `mujoco.MjModel.from_xml_path`.
        """
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.spec.compile()  # to_xml needs a compiled spec
        with _xml_precision(17):
            xml = self.spec.to_xml()
        if copy_meshes:
            import xml.etree.ElementTree as ET

            root = ET.fromstring(xml)
            mdir = path.parent / "meshes"
            mdir.mkdir(exist_ok=True)
            for m in root.iter("mesh"):
                if m.get("file"):
                    src = Path(m.get("file"))
                    dst = mdir / f"{m.get('name') or src.stem}{src.suffix}"
                    shutil.copyfile(src, dst)
                    m.set("file", f"meshes/{dst.name}")
            xml = ET.tostring(root, encoding="unicode")
        path.write_text(xml)
        return path

    # ---- state --------------------------------------------------------------------------------------------
    def _require(self, model):
        if model is None:
            model = self.model
        if model is None or self.robot_map is None:
            raise RuntimeError("Scene.compile() must be called before using states")
        return model

    def set_state(self, data: mujoco.MjData, q: np.ndarray, v: np.ndarray | None = None,
                  model: mujoco.MjModel | None = None, forward: bool = True) -> None:
        """Write the robot state (Pinocchio q (25), v (24), zero if None) into `data`; mj_forward if asked."""
        model = self._require(model)
        q = np.asarray(q, dtype=float)
        if q.shape != (self.robot.nq,):
            raise ValueError(f"q must have shape ({self.robot.nq},), got {q.shape}")
        v = np.zeros(self.robot.nv) if v is None else np.asarray(v, dtype=float)
        if v.shape != (self.robot.nv,):
            raise ValueError(f"v must have shape ({self.robot.nv},), got {v.shape}")
        rm = self.robot_map
        data.qpos[rm.qpos_slice] = convert.q_to_qpos(q)
        data.qvel[rm.qvel_slice] = convert.v_to_qvel(q, v)
        if forward:
            mujoco.mj_forward(model, data)

    def get_state(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """The robot state (q, v) in Pinocchio convention from `data` (quaternion normalised)."""
        self._require(None)
        rm = self.robot_map
        q = convert.qpos_to_q(data.qpos[rm.qpos_slice])
        q[3:7] /= np.linalg.norm(q[3:7])
        return q, convert.qvel_to_v(q, data.qvel[rm.qvel_slice])

    def set_torques(self, data: mujoco.MjData, tau: np.ndarray) -> None:
        """Joint torques [N m] (18, Pinocchio joint order) into the robot's motors (clipped by MuJoCo)."""
        self._require(None)
        data.ctrl[self.robot_map.actuators] = np.asarray(tau, dtype=float)
