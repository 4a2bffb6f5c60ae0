"""Manipulation props with their own dynamics, their placement, and grasping by equality constraints.

Props (each added to a `roloma_sim.scene.Scene` before `compile()`):
- `add_wheel`: a hand wheel on a hinge with damping and dry friction, on a post behind it. Wheel frame
  as in the turn_wheel task: z = axis towards the robot, rim point p(θ) = c + r (cos θ x + sin θ y); the
  hinge angle is θ - θ0 (θ0 = grasp angle of the task). A handle knob sits on the rim at θ0 and spins freely
  (its own hinge); the gripper attaches to it with a *connect* (ball) constraint, so its orientation
  need not follow the wheel.
- `add_lever`: a lever on a hinge with a spring pushing it up against its rest stop (joint limits).
  Pivot frame as in the pull_lever task: z = hinge axis, handle at c + L (cos φ x + sin φ y); the hinge
  angle *is* φ (rest 60° → pulled to -20°). Grasped by a connect constraint at the handle.
- `add_gate_ramp`: a ramp and, next to its top, a gate panel on a vertical hinge (damping, weak closing
  spring), with a handle (connect).
- `add_bucket_pulley`: a bucket on the ground hanging from a rope (a length-limited spatial tendon) that
  runs over a pulley (a wrapped cylinder) to a handle lying on a platform; pulling the handle lifts the
  bucket. Handle grasped by a weld.
- `add_object`: a box on the ground (free body), grasped by a weld.

Every prop has a *target site* (`<name>_target`, the frame a task refers to and motion capture reports)
and zero or more *grasp sites* (`<name>_grasp`). `GraspManager` owns one inactive equality constraint
per grasp site between the robot's end-effector body and the handle body: `grasp()` activates the nearest
one within a tolerance (anchors set so the end-effector point and the grasp point coincide), `release()`
deactivates it. Contacts between the last arm links and graspable bodies are excluded (a gripper holds,
it does not collide with what it holds).

`default_layout()` places the props at "stations" (robot standing poses 2.5-4 m apart) so they never
overlap; the prop of the chosen task sits at the task's default target for the robot at the origin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import mujoco
import numpy as np

GRASP_TOLERANCE = 0.05     # [m] capture range of the gripper: a handle this close is grasped

# Contact bits: structural prop geoms behave like the environment (collide with robot, floor, props).
_RGBA = {"metal": [0.55, 0.57, 0.6, 1.0], "red": [0.75, 0.12, 0.1, 1.0], "yellow": [0.9, 0.75, 0.1, 1.0],
         "wood": [0.55, 0.4, 0.25, 1.0], "blue": [0.15, 0.3, 0.7, 1.0], "rope": [0.8, 0.75, 0.6, 1.0]}


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _capsule_between(scene, body, a, b, radius, rgba, name="", contact=True):
    a, b = np.asarray(a, float), np.asarray(b, float)
    c = 0.5 * (a + b)
    d = b - a
    L = float(np.linalg.norm(d))
    z = d / L
    x = np.cross(z, [0, 0, 1.0]) if abs(z[2]) < 0.9 else np.cross(z, [1.0, 0, 0])
    x /= np.linalg.norm(x)
    R = np.column_stack([x, np.cross(z, x), z])
    g = scene.env_geom(body, name=name, type="capsule", size=[radius, 0.5 * L], pos=c, quat=_quat(R), rgba=rgba)
    if not contact:
        g.contype = g.conaffinity = 0
    return g


def _exclude(scene, a: str, b: str) -> None:
    """No contacts between bodies a and b (parts of one prop that touch by construction)."""
    ex = scene.spec.add_exclude()
    ex.bodyname1, ex.bodyname2 = a, b


def _visual(g):
    g.contype = g.conaffinity = 0
    return g


# ---- descriptions --------------------------------------------------------------------------------------
@dataclass
class GraspPoint:
    name: str            # grasp site name
    body: str            # body the constraint attaches to
    kind: str            # "connect" (ball) | "weld"
    prop: str


@dataclass
class PropInfo:
    """What the simulator needs to know about a prop after it is built."""

    name: str
    kind: str                                   # wheel | lever | gate | bucket | object
    target_site: str
    joints: list[str] = field(default_factory=list)      # hinge joints reported as prop angles
    free_bodies: list[str] = field(default_factory=list)  # bodies with free joints (positions reported)
    grasps: list[GraspPoint] = field(default_factory=list)
    exclude_bodies: list[str] = field(default_factory=list)  # no contact with the gripper links
    initial_qpos: dict[str, float] = field(default_factory=dict)   # joint -> angle at start
    params: dict = field(default_factory=dict)


@dataclass
class PropPlacement:
    """A prop to build: kind, world pose (position [m], rotation 3x3 of its target frame), parameters."""

    name: str
    kind: str
    position: Sequence[float]
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    params: dict = field(default_factory=dict)


# ---- builders -------------------------------------------------------------------------------------------
def add_wheel(scene, name: str, position, rotation, radius: float = 0.15, start_angle_deg: float = 90.0,
              mass: float = 2.0, damping: float = 0.15, frictionloss: float = 0.25,
              post: bool = True) -> PropInfo:
    """Hand wheel centred at `position` with wheel frame `rotation` (columns x, y, z; z towards the robot)."""
    R = np.asarray(rotation, dtype=float)
    c = np.asarray(position, dtype=float)
    r = float(radius)
    th0 = math.radians(start_angle_deg)
    z = R[:, 2]

    def build_stand(sc, body):
        # axle behind the hub (away from the robot) and a pillar down to the floor
        back = c - 0.12 * z
        _capsule_between(sc, body, c - 0.015 * z, back, 0.02, _RGBA["metal"], name=f"{name}_axle")
        floor_z = -sc.surface_offset
        foot = np.array([back[0], back[1], floor_z])
        _capsule_between(sc, body, back, foot + [0, 0, 0.03], 0.035, _RGBA["metal"], name=f"{name}_pillar")
        sc.env_geom(body, name=f"{name}_plate", type="box", size=[0.15, 0.15, 0.015],
                    pos=foot + [0, 0, 0.015], rgba=_RGBA["metal"])
        s = body.add_site()
        s.name = f"{name}_target"
        s.pos, s.quat = list(c), list(_quat(R))
        s.size = [0.02, 0, 0]

    def build_wheel(sc, body):
        j = body.add_joint()
        j.name = f"{name}_hinge"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = [0.0, 0.0, 1.0]
        j.damping = [float(damping), 0.0, 0.0]
        j.frictionloss = float(frictionloss)
        j.armature = 0.002
        nseg = 16
        for k in range(nseg):
            a0, a1 = 2 * math.pi * k / nseg, 2 * math.pi * (k + 1) / nseg
            p0 = [r * math.cos(a0), r * math.sin(a0), 0.0]
            p1 = [r * math.cos(a1), r * math.sin(a1), 0.0]
            _capsule_between(sc, body, p0, p1, 0.012, _RGBA["red"], name=f"{name}_rim{k}")
        for k in range(3):
            a = th0 + math.pi / 3 + 2 * math.pi * k / 3
            _capsule_between(sc, body, [0, 0, 0], [0.95 * r * math.cos(a), 0.95 * r * math.sin(a), 0], 0.008,
                             _RGBA["red"], name=f"{name}_spoke{k}")
        sc.env_geom(body, name=f"{name}_hub", type="cylinder", size=[0.03, 0.02], rgba=_RGBA["red"])
        sc.set_inertia(body, mass, [0.5 * mass * r * r, 0.5 * mass * r * r, mass * r * r])

    def build_handle(sc, body):
        j = body.add_joint()
        j.name = f"{name}_handle_spin"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = [0.0, 0.0, 1.0]
        j.damping = [0.002, 0.0, 0.0]
        j.armature = 0.0005
        g = sc.env_geom(body, name=f"{name}_knob", type="cylinder", size=[0.014, 0.03], pos=[0, 0, 0.03],
                        rgba=_RGBA["yellow"])
        _visual(g)
        s = body.add_site()
        s.name = f"{name}_grasp"
        s.size = [0.012, 0, 0]
        sc.set_inertia(body, 0.05, [2e-5, 2e-5, 5e-6], ipos=[0, 0, 0.03])

    stand = scene.add_prop(f"{name}_stand", build_stand)
    wheel = scene.add_prop(name, build_wheel, pos=c, quat=_quat(R))
    scene.add_prop(f"{name}_handle", build_handle, pos=[r * math.cos(th0), r * math.sin(th0), 0.0], parent=wheel)
    _exclude(scene, stand.name, name)
    _exclude(scene, stand.name, f"{name}_handle")
    return PropInfo(name, "wheel", f"{name}_target", joints=[f"{name}_hinge"],
                    grasps=[GraspPoint(f"{name}_grasp", f"{name}_handle", "connect", name)],
                    exclude_bodies=[name, f"{name}_handle"],
                    params={"radius": r, "start_angle_deg": start_angle_deg})


def add_lever(scene, name: str, position, rotation, length: float = 0.30, rest_angle_deg: float = 60.0,
              final_angle_deg: float = -20.0, mass: float = 0.4, stiffness: float = 1.5,
              spring_ref_deg: float = 90.0, damping: float = 0.05) -> PropInfo:
    """Lever with its pivot at `position`, pivot frame `rotation` (z = hinge axis). Hinge angle = φ."""
    R = np.asarray(rotation, dtype=float)
    c = np.asarray(position, dtype=float)
    L = float(length)
    x, z = R[:, 0], R[:, 2]

    def build_base(sc, body):
        # pivot housing on the far side of the lever plane (-z), a pillar behind it down to the floor
        house = c - 0.05 * z
        sc.env_geom(body, name=f"{name}_housing", type="box", size=[0.05, 0.05, 0.03], pos=house,
                    quat=_quat(R), rgba=_RGBA["metal"])
        back = house - 0.0 * z + 0.12 * (-x)     # behind the pivot, away from the robot (handle side is +x)
        _capsule_between(sc, body, house, back, 0.02, _RGBA["metal"], name=f"{name}_bracket")
        floor_z = -sc.surface_offset
        _capsule_between(sc, body, back, [back[0], back[1], floor_z + 0.03], 0.03, _RGBA["metal"],
                         name=f"{name}_pillar")
        sc.env_geom(body, name=f"{name}_plate", type="box", size=[0.12, 0.12, 0.015],
                    pos=[back[0], back[1], floor_z + 0.015], rgba=_RGBA["metal"])
        s = body.add_site()
        s.name = f"{name}_target"
        s.pos, s.quat = list(c), list(_quat(R))
        s.size = [0.02, 0, 0]

    def build_lever(sc, body):
        j = body.add_joint()
        j.name = f"{name}_hinge"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = [0.0, 0.0, 1.0]
        lo, hi = math.radians(min(final_angle_deg, rest_angle_deg) - 10.0), math.radians(rest_angle_deg)
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.range = [lo, hi]
        j.stiffness = [float(stiffness), 0.0, 0.0]
        j.springref = math.radians(spring_ref_deg)
        j.damping = [float(damping), 0.0, 0.0]
        j.armature = 0.001
        _capsule_between(sc, body, [0, 0, 0], [L, 0, 0], 0.012, _RGBA["yellow"], name=f"{name}_arm")
        # handle across the lever plane (along the hinge axis), visual only (the gripper holds it)
        g = sc.env_geom(body, name=f"{name}_handle", type="capsule", size=[0.016, 0.05], pos=[L, 0, 0],
                        rgba=_RGBA["red"])
        _visual(g)
        s = body.add_site()
        s.name = f"{name}_grasp"
        s.pos = [L, 0.0, 0.0]
        s.size = [0.012, 0, 0]
        I_end = mass * L * L / 3.0
        sc.set_inertia(body, mass, [0.002, I_end, I_end], ipos=[0.5 * L, 0, 0])

    scene.add_prop(f"{name}_base", build_base)
    scene.add_prop(name, build_lever, pos=c, quat=_quat(R))
    _exclude(scene, f"{name}_base", name)
    return PropInfo(name, "lever", f"{name}_target", joints=[f"{name}_hinge"],
                    grasps=[GraspPoint(f"{name}_grasp", name, "connect", name)], exclude_bodies=[name],
                    initial_qpos={f"{name}_hinge": math.radians(rest_angle_deg)},
                    params={"length": L, "rest_angle_deg": rest_angle_deg, "final_angle_deg": final_angle_deg})


def add_gate_ramp(scene, name: str, position, yaw: float = 0.0, incline_deg: float = 8.0,
                  ramp_length: float = 1.4, ramp_width: float = 1.0, gate_width: float = 0.8,
                  gate_height: float = 0.9) -> PropInfo:
    """A ramp starting at `position` (its low end, world) rising along `yaw`, and a gate on a vertical
    hinge beside its top end, closing across the path beyond the ramp. Hinge angle 0 = closed."""
    p0 = np.asarray(position, dtype=float)
    Rz = _rot_z(yaw)
    fwd, left = Rz[:, 0], Rz[:, 1]
    inc = math.radians(incline_deg)
    centre = p0 + 0.5 * ramp_length * math.cos(inc) * fwd + [0, 0, 0.5 * ramp_length * math.sin(inc)]
    scene.add_ramp(f"{name}_ramp", centre, inc, size=(ramp_length, ramp_width), yaw=yaw)
    top = p0 + ramp_length * math.cos(inc) * fwd + [0, 0, ramp_length * math.sin(inc)]
    # landing plate after the ramp (top at the ramp's top height) so the gate is reachable from the ramp
    land = top + 0.4 * fwd
    floor_z = -scene.surface_offset
    h_land = float(top[2])
    scene.env_geom(None, name=f"{name}_landing", type="box", size=[0.4, 0.5 * ramp_width, 0.5 * h_land],
                   pos=[land[0], land[1], floor_z + 0.5 * h_land], quat=_quat(Rz), rgba=_RGBA["wood"])
    hinge = top + 0.5 * fwd + 0.5 * ramp_width * left

    def build_post(sc, body):
        _capsule_between(sc, body, [hinge[0], hinge[1], floor_z], [hinge[0], hinge[1], top[2] + gate_height + 0.05],
                         0.03, _RGBA["metal"], name=f"{name}_post")
        s = body.add_site()
        s.name = f"{name}_target"
        s.pos = [hinge[0], hinge[1], top[2]]
        s.quat = list(_quat(Rz))
        s.size = [0.02, 0, 0]

    def build_gate(sc, body):
        j = body.add_joint()
        j.name = f"{name}_hinge"
        j.type = mujoco.mjtJoint.mjJNT_HINGE
        j.axis = [0.0, 0.0, 1.0]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.range = [math.radians(-100.0), math.radians(5.0)]   # opens away from the ramp (negative)
        j.damping = [2.0, 0.0, 0.0]
        j.stiffness = [2.0, 0.0, 0.0]
        j.springref = 0.0
        # panel along -left (across the path) in the gate body frame (= yaw frame at the hinge)
        sc.env_geom(body, name=f"{name}_panel", type="box", size=[0.015, 0.5 * gate_width, 0.5 * gate_height],
                    pos=[0, -0.5 * gate_width - 0.04, 0.5 * gate_height + 0.05], rgba=_RGBA["blue"])
        g = sc.env_geom(body, name=f"{name}_knob", type="capsule", size=[0.015, 0.05],
                        pos=[-0.05, -gate_width + 0.05, 0.6 * gate_height],
                        quat=_quat(np.array([[0, 0, 1.0], [0, 1.0, 0], [-1.0, 0, 0]])), rgba=_RGBA["yellow"])
        _visual(g)
        s = body.add_site()
        s.name = f"{name}_grasp"
        s.pos = [-0.05, -gate_width + 0.05, 0.6 * gate_height]
        s.size = [0.012, 0, 0]
        m = 6.0
        sc.set_inertia(body, m, [m * gate_width ** 2 / 3, m * gate_width ** 2 / 3 + m * gate_height ** 2 / 12,
                                 m * gate_height ** 2 / 12], ipos=[0, -0.5 * gate_width, 0.5 * gate_height])

    scene.add_prop(f"{name}_post", build_post)
    scene.add_prop(name, build_gate, pos=[hinge[0], hinge[1], top[2]], quat=_quat(Rz))
    _exclude(scene, f"{name}_post", name)
    return PropInfo(name, "gate", f"{name}_target", joints=[f"{name}_hinge"],
                    grasps=[GraspPoint(f"{name}_grasp", name, "connect", name)], exclude_bodies=[name],
                    params={"incline_deg": incline_deg, "ramp_start": p0.tolist(), "yaw": yaw})


def add_bucket_pulley(scene, name: str, position, yaw: float = 0.0, bucket_mass: float = 1.1,
                      platform_height: float = 0.35, pulley_height: float = 1.3) -> PropInfo:
    """Handle on a platform at `position` (+x = towards the pulley, rotated by yaw), rope over a pulley
    1 m further, down to a bucket on the ground beyond it."""
    p = np.asarray(position, dtype=float)
    Rz = _rot_z(yaw)
    fwd = Rz[:, 0]
    floor_z = -scene.surface_offset
    plat_c = p + 0.25 * fwd
    pulley = p + 0.9 * fwd
    bucket = p + 1.25 * fwd

    def build_frame(sc, body):
        sc.env_geom(body, name=f"{name}_platform", type="box", size=[0.35, 0.3, 0.5 * platform_height],
                    pos=[plat_c[0], plat_c[1], floor_z + 0.5 * platform_height], quat=_quat(Rz), rgba=_RGBA["wood"])
        _capsule_between(sc, body, [pulley[0], pulley[1], floor_z], [pulley[0], pulley[1], pulley_height - 0.08],
                         0.03, _RGBA["metal"], name=f"{name}_mast")
        g = sc.env_geom(body, name=f"{name}_pulley", type="cylinder", size=[0.05, 0.02],
                        pos=[pulley[0], pulley[1], pulley_height],
                        quat=_quat(Rz @ np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])), rgba=_RGBA["metal"])
        _visual(g)
        for side, off in (("in", -0.05), ("out", 0.05)):
            s = body.add_site()
            s.name = f"{name}_pulley_{side}"
            s.pos = list(pulley + off * fwd + [0, 0, pulley_height - pulley[2] + 0.045])
            s.size = [0.008, 0, 0]

    def build_handle(sc, body):
        body.add_freejoint().name = f"{name}_handle_free"
        sc.env_geom(body, name=f"{name}_handle_bar", type="capsule", size=[0.015, 0.06],
                    quat=_quat(np.array([[0, 0, 1.0], [1.0, 0, 0], [0, 1.0, 0]])), rgba=_RGBA["yellow"])
        s = body.add_site()
        s.name = f"{name}_grasp"
        s.size = [0.012, 0, 0]
        s2 = body.add_site()
        s2.name = f"{name}_rope_a"
        s2.pos = [0.02, 0, 0]
        s2.size = [0.005, 0, 0]
        sc.set_inertia(body, 0.2, [2e-4, 2e-4, 2e-4])

    def build_bucket(sc, body):
        body.add_freejoint().name = f"{name}_bucket_free"
        sc.env_geom(body, name=f"{name}_bucket_bottom", type="box", size=[0.11, 0.11, 0.01], pos=[0, 0, 0.01],
                    rgba=_RGBA["blue"])
        for k in range(4):
            a = k * math.pi / 2
            # walls start above the bottom plate: only the plate touches the floor (cheap contacts)
            sc.env_geom(body, name=f"{name}_bucket_wall{k}", type="box", size=[0.01, 0.09, 0.1],
                        pos=[0.11 * math.cos(a), 0.11 * math.sin(a), 0.125],
                        quat=_quat(_rot_z(a)), rgba=_RGBA["blue"])
        s = body.add_site()
        s.name = f"{name}_rope_b"
        s.pos = [0, 0, 0.3]
        s.size = [0.005, 0, 0]
        sc.set_inertia(body, bucket_mass, [0.02, 0.02, 0.015], ipos=[0, 0, 0.1])

    scene.add_prop(f"{name}_frame", build_frame)
    hz = floor_z + platform_height + 0.015 + scene.surface_offset * 0.0
    scene.add_prop(f"{name}_handle", build_handle, pos=[p[0], p[1], hz], quat=_quat(Rz))
    scene.add_prop(f"{name}_bucket", build_bucket, pos=[bucket[0], bucket[1], floor_z + 0.001], quat=_quat(Rz))
    # target site: the handle's rest pose (world-fixed, like a marker on the platform)
    t = scene.spec.worldbody.add_site()
    t.name = f"{name}_target"
    t.pos, t.quat = [p[0], p[1], hz], list(_quat(Rz))
    t.size = [0.02, 0, 0]
    # the rope: handle -> pulley -> bucket, at most its rest length (slack allowed)
    a = np.array([p[0], p[1], hz]) + 0.02 * fwd
    top_in = pulley + [0, 0, pulley_height - pulley[2] + 0.045] - 0.05 * fwd
    top_out = top_in + 0.1 * fwd
    b = np.array([bucket[0], bucket[1], floor_z + 0.3])
    length = np.linalg.norm(top_in - a) + 0.1 + np.linalg.norm(b - top_out)
    ten = scene.spec.add_tendon()
    ten.name = f"{name}_rope"
    ten.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    ten.range = [0.0, float(length) + 0.005]
    ten.width = 0.006
    ten.rgba = _RGBA["rope"]
    ten.wrap_site(f"{name}_rope_a")
    ten.wrap_site(f"{name}_pulley_in")
    ten.wrap_site(f"{name}_pulley_out")
    ten.wrap_site(f"{name}_rope_b")
    return PropInfo(name, "bucket", f"{name}_target", free_bodies=[f"{name}_handle", f"{name}_bucket"],
                    grasps=[GraspPoint(f"{name}_grasp", f"{name}_handle", "weld", name)],
                    exclude_bodies=[f"{name}_handle"], params={"bucket_mass": bucket_mass, "rope_length": length})


def add_object(scene, name: str, position, size: float = 0.05, mass: float = 0.3) -> PropInfo:
    """A box of half size `size` resting on the ground at `position` (x, y; z ignored)."""
    p = np.asarray(position, dtype=float)
    floor_z = -scene.surface_offset

    def build(sc, body):
        body.add_freejoint().name = f"{name}_free"
        sc.env_geom(body, name=f"{name}_box", type="box", size=[size] * 3, rgba=_RGBA["yellow"])
        s = body.add_site()
        s.name = f"{name}_grasp"
        s.pos = [0, 0, 0]
        s.size = [0.01, 0, 0]
        s2 = body.add_site()
        s2.name = f"{name}_target"
        s2.size = [0.015, 0, 0]
        I = mass * (2 * size) ** 2 / 6
        sc.set_inertia(body, mass, [I, I, I])

    scene.add_prop(name, build, pos=[p[0], p[1], floor_z + size + 0.001])
    return PropInfo(name, "object", f"{name}_target", free_bodies=[name],
                    grasps=[GraspPoint(f"{name}_grasp", name, "weld", name)], exclude_bodies=[name])


BUILDERS = {"wheel": add_wheel, "lever": add_lever, "gate": add_gate_ramp, "bucket": add_bucket_pulley,
            "object": add_object}


# ---- layouts ----------------------------------------------------------------------------------------------
TASK_PROPS = {"turn_wheel": "wheel", "pull_lever": "lever"}


def _rot_from(rot) -> np.ndarray:
    return np.asarray(rot, dtype=float).reshape(3, 3)


def task_placement(robot, task: str, q_start: np.ndarray | None = None, params: dict | None = None,
                   target_position=None, target_rotation=None) -> PropPlacement:
    """The prop of `task` at the task's target: given (world position / rotation, e.g. from a trajectory's
    meta['task_params']) or the task's default target for the robot at `q_start` (default standing)."""
    from roloma_planner.tasks import get_task

    t = get_task(task)
    p = t.resolve_params({k: v for k, v in (params or {}).items() if k in t.defaults()})
    if target_position is None:
        T = t.default_target(robot, robot.q_standing if q_start is None else np.asarray(q_start), p)
        pos, R = T.translation.copy(), T.rotation.copy()
    else:
        pos, R = np.asarray(target_position, dtype=float), _rot_from(target_rotation)
    if task == "turn_wheel":
        return PropPlacement("wheel", "wheel", pos, R, {"radius": float(p["radius"]),
                                                        "start_angle_deg": float(p["start_angle_deg"])})
    if task == "pull_lever":
        return PropPlacement("lever", "lever", pos, R, {"length": float(p["length"]),
                                                        "rest_angle_deg": float(p["rest_angle_deg"]),
                                                        "final_angle_deg": float(p["final_angle_deg"])})
    raise ValueError(f"no prop for task '{task}' (known: {sorted(TASK_PROPS)})")


MIN_PROP_GAP = 0.35     # [m] horizontal distance below which two hinge props would overlap


def default_layout(robot, task: str | None = "turn_wheel", primary: PropPlacement | None = None,
                   props: Sequence[str] = ("wheel", "lever", "gate", "bucket", "object")) -> list[PropPlacement]:
    """All props at stations around the origin. The prop of `task` (or `primary`) is in front of the
    robot standing at the origin; the other of wheel/lever at its own default target when that is clear of
    it (the defaults put them side by side), else at y = +2.5 m (its task's default target for a robot
    standing at (0, 2.5)); gate and
    ramp at y = -3 m, bucket handle at x = -2.4 m (pulley and bucket beyond it), object at (2.5, 2.5)."""
    placements: list[PropPlacement] = []
    if primary is None and task is not None:
        primary = task_placement(robot, task)
    used = {primary.kind} if primary is not None else set()
    if primary is not None:
        placements.append(primary)
    side = np.array([0.0, 2.5, 0.0])
    for kind in props:
        if kind in used:
            continue
        if kind in ("wheel", "lever"):
            task_name = "turn_wheel" if kind == "wheel" else "pull_lever"
            pl = task_placement(robot, task_name)
            # at its own default target if that is clear of the props already placed (the default wheel and
            # lever targets stand side by side in front of the robot); else at a station further left
            clear = all(np.linalg.norm(np.asarray(pl.position)[:2] - np.asarray(o.position)[:2]) > MIN_PROP_GAP
                        for o in placements if o.kind in ("wheel", "lever"))
            if not clear:
                pl.position = np.asarray(pl.position) + side
                side = side + np.array([0.0, 2.5, 0.0])
            placements.append(pl)
        elif kind == "gate":
            placements.append(PropPlacement("gate", "gate", [0.6, -3.0, 0.0], np.eye(3), {}))
        elif kind == "bucket":
            # handle platform facing the robot's station at the origin, rope running away from it
            placements.append(PropPlacement("bucket", "bucket", [-2.4, 0.0, 0.0], _rot_z(math.pi), {}))
        elif kind == "object":
            placements.append(PropPlacement("object", "object", [2.5, 2.5, 0.0], np.eye(3), {}))
        else:
            raise ValueError(f"unknown prop kind '{kind}' (known: {sorted(BUILDERS)})")
    return placements


def build_props(scene, placements: Sequence[PropPlacement]) -> list[PropInfo]:
    """Add the props to `scene` (before compile); returns their descriptions."""
    infos = []
    for pl in placements:
        if pl.kind in ("wheel", "lever"):
            info = BUILDERS[pl.kind](scene, pl.name, pl.position, pl.rotation, **pl.params)
        elif pl.kind in ("gate", "bucket"):
            yaw = math.atan2(pl.rotation[1, 0], pl.rotation[0, 0])
            info = BUILDERS[pl.kind](scene, pl.name, pl.position, yaw=yaw, **pl.params)
        elif pl.kind == "object":
            info = add_object(scene, pl.name, pl.position, **pl.params)
        else:
            raise ValueError(f"unknown prop kind '{pl.kind}'")
        infos.append(info)
    return infos


def add_grasp_constraints(scene, infos: Sequence[PropInfo], arm_bodies: Sequence[str], ee_body: str) -> None:
    """One inactive equality per grasp point (EE body <-> handle body) and contact exclusions between the
    gripper links `arm_bodies` and the graspable bodies."""
    for info in infos:
        for gp in info.grasps:
            eq = scene.spec.add_equality()
            eq.name = f"grasp_{gp.name}"
            eq.type = mujoco.mjtEq.mjEQ_CONNECT if gp.kind == "connect" else mujoco.mjtEq.mjEQ_WELD
            eq.objtype = mujoco.mjtObj.mjOBJ_BODY
            eq.name1, eq.name2 = ee_body, gp.body
            eq.active = False
            eq.solref = [0.02, 1.0]
        for b in info.exclude_bodies:
            for a in arm_bodies:
                ex = scene.spec.add_exclude()
                ex.bodyname1, ex.bodyname2 = a, b


# ---- grasping at run time ----------------------------------------------------------------------------------
class GraspManager:
    """Activates / deactivates the grasp equalities of a compiled model.

    ee_site: the end-effector site id (its body is the equalities' body1)."""

    def __init__(self, model: mujoco.MjModel, infos: Sequence[PropInfo], ee_site: int,
                 tolerance: float = GRASP_TOLERANCE):
        self.model = model
        self.ee_site = int(ee_site)
        self.ee_body = int(model.site_bodyid[ee_site])
        self.tolerance = float(tolerance)
        self.points: dict[str, dict] = {}
        for info in infos:
            for gp in info.grasps:
                eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{gp.name}")
                site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, gp.name)
                if eq < 0 or site < 0:
                    raise ValueError(f"grasp point {gp.name}: equality or site missing in the model")
                self.points[gp.name] = {"eq": eq, "site": site, "body": int(model.site_bodyid[site]),
                                        "kind": gp.kind, "prop": gp.prop}
        self.active: str | None = None
        self.log: list[str] = []

    def distances(self, data: mujoco.MjData) -> dict[str, float]:
        """[m] from the end effector to each grasp point."""
        p = data.site_xpos[self.ee_site]
        return {n: float(np.linalg.norm(data.site_xpos[g["site"]] - p)) for n, g in self.points.items()}

    def grasp(self, data: mujoco.MjData, name: str | None = None, prop: str | None = None,
              tolerance: float | None = None) -> tuple[bool, str]:
        """Attach the nearest grasp point (optionally of `prop` or named `name`) within the tolerance."""
        if self.active is not None:
            return False, f"already holding {self.active}"
        tol = self.tolerance if tolerance is None else float(tolerance)
        dist = self.distances(data)
        cands = {n: d for n, d in dist.items()
                 if (name is None or n == name) and (prop is None or self.points[n]["prop"] == prop)}
        if not cands:
            return False, "no such grasp point" + (f" ({name or prop})" if (name or prop) else "")
        best = min(cands, key=cands.get)
        if cands[best] > tol:
            return False, f"{best} is {cands[best] * 100:.1f} cm from the gripper (tolerance {tol * 100:.1f} cm)"
        g = self.points[best]
        m = self.model
        # anchor on body1 (EE body): the EE site point; on body2: the grasp site point
        a1 = m.site_pos[self.ee_site].copy()
        if m.site_bodyid[self.ee_site] != self.ee_body:
            raise RuntimeError("end-effector site is not on the equality's body")
        a2 = m.site_pos[g["site"]].copy()
        if g["kind"] == "connect":
            m.eq_data[g["eq"], 0:3] = a1
            m.eq_data[g["eq"], 3:6] = a2
        else:
            # weld: keep the current relative orientation, make the two points coincide
            R1 = data.xmat[self.ee_body].reshape(3, 3)
            R2 = data.xmat[g["body"]].reshape(3, 3)
            p1 = data.xpos[self.ee_body] + R1 @ a1            # EE point in world
            p2_origin_target = p1 - R2 @ a2                    # body2 origin so that its grasp point is at p1
            rel_p = R1.T @ (p2_origin_target - data.xpos[self.ee_body])
            rel_q = _quat(R1.T @ R2)
            m.eq_data[g["eq"], 0:3] = a2          # anchor in body2
            m.eq_data[g["eq"], 3:6] = rel_p       # body2 pose in body1
            m.eq_data[g["eq"], 6:10] = rel_q
            m.eq_data[g["eq"], 10] = 1.0
        data.eq_active[g["eq"]] = 1
        self.active = best
        msg = f"grasped {best} ({g['kind']}) at {cands[best] * 100:.1f} cm"
        self.log.append(msg)
        return True, msg

    def release(self, data: mujoco.MjData) -> tuple[bool, str]:
        if self.active is None:
            return False, "not holding anything"
        g = self.points[self.active]
        data.eq_active[g["eq"]] = 0
        msg = f"released {self.active}"
        self.active = None
        self.log.append(msg)
        return True, msg

    @property
    def active_prop(self) -> str | None:
        """The prop of the held grasp point (None if none)."""
        return self.points[self.active]["prop"] if self.active is not None else None

    def residual(self, data: mujoco.MjData) -> float:
        """[m] distance between the end effector and the held grasp point (0 if none)."""
        if self.active is None:
            return 0.0
        return float(np.linalg.norm(data.site_xpos[self.points[self.active]["site"]] - data.site_xpos[self.ee_site]))
