"""Manipulation props: MJCF files under `models/props/` composed into the scene, and grasping by equality constraints.

Each prop kind is one file `models/props/<kind>.xml` (`roloma_planner.config.models_dir()`): its bodies, joints,
geoms, inertias, contact exclusions, sites and tendons, drawn in the prop's own frame (the file's header says
which). `build_prop` loads it with `mujoco.MjSpec.from_file`, sets the few elements that follow a parameter or the
placement (the `_fit_<kind>` functions below), and attaches it into the scene at its placement
(`roloma_sim.scene.Scene.attach_prop`); element names stay as in the file (`wheel_hinge`, `lever_grasp`, ...), a
placement named other than its kind replaces the leading kind in each.
- wheel / lever hang on a stand: placed at the task's target frame (position [m], rotation, world); a frame
  `<kind>_foot` is put on the floor below the pillar.
- gate / bucket / object stand on the ground: placed at (x, y) with the heading (yaw) of the placement's rotation.
- Custom numerics `<kind>_<param>` in a file are its parameters with their defaults (the values the file is drawn
  for): wheel radius / start_angle_deg, lever length / rest_angle_deg / final_angle_deg / overtravel_deg, bucket
  rope_slack; `task_placement` passes the task parameters of those names. The numerics are not attached.
- Frames named `*_floor` hold what stands on the ground: the MuJoCo floor lies the robot's foot radius below the
  planner's surfaces (see roloma_sim.scene), so each is put that far down along its parent's z.
- Friction, solref, solimp, condim and margin of every prop geom come from the sim config (`config/sim.yaml`
  contact, friction = robot.mu), like the floor's; contact bits (visual-only geoms 0/0) come from the file.

What the simulator needs is derived from the file (`PropInfo`): the target site `<name>_target` (the frame a task
refers to and motion capture reports), the hinge `<name>_hinge` reported as the prop's angle, bodies with a free
joint (positions reported), and a grasp point per `*_grasp` site: a weld when its body moves freely, else a ball
(connect) constraint, so that the gripper need not follow the handle's orientation. `GraspManager` owns one
inactive equality constraint per grasp site between the robot's end-effector body and the handle body: `grasp()`
activates the nearest one within a tolerance (anchors set so that the end-effector point and the grasp point
coincide), `release()` deactivates it. Contacts between the last arm links and the grasp bodies (and the moving
bodies that carry them) are excluded: a gripper holds, it does not collide with what it holds.

`default_layout()` places the props at "stations" (robot standing poses 2.5-4 m apart) so they never overlap; the
prop of the chosen task sits at the task's default target for the robot at the origin.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import mujoco
import numpy as np

from roloma_planner.config import load_config, models_dir
from roloma_planner.model.geometry import rot_z, yaw_of
from roloma_sim.model import apply_contact_params
from roloma_sim.pin_mujoco import quat_wxyz_from_matrix
from roloma_sim.settings import FacilitySettings

GRASP_TOLERANCE = 0.05     # [m] capture range of the gripper: a handle this close is grasped
KINDS = ("wheel", "lever", "gate", "bucket", "object")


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


# ---- the files ------------------------------------------------------------------------------------------
def prop_file(kind: str) -> Path:
    """`models/props/<kind>.xml` (see `roloma_planner.config.models_dir`)."""
    if kind not in KINDS:
        raise ValueError(f"unknown prop kind '{kind}' (known: {sorted(KINDS)})")
    path = models_dir() / "props" / f"{kind}.xml"
    if not path.is_file():
        raise FileNotFoundError(f"roloma prop model not found: {path}")
    return path


def _load(kind: str) -> tuple[mujoco.MjSpec, dict[str, float]]:
    """The prop's spec, and its parameters (custom numerics `<kind>_<param>`, removed from the spec)."""
    spec = mujoco.MjSpec.from_file(str(prop_file(kind)))
    params = {}
    for n in list(spec.numerics):
        params[n.name.removeprefix(f"{kind}_")] = float(n.data[0])
        spec.delete(n)
    return spec, params


def prop_parameters(kind: str) -> dict[str, float]:
    """The parameters of a prop kind and their defaults (units in their names or in the file)."""
    return _load(kind)[1]


# ---- parameters and placement: the elements that follow them ---------------------------------------------
def _floor_frames(spec: mujoco.MjSpec, offset: float) -> None:
    """Put each `*_floor` frame `offset` [m] (the foot radius) below its parent's origin, along its parent's z."""
    for f in spec.frames:
        if f.name.endswith("_floor"):
            f.pos = [0.0, 0.0, -float(offset)]


def _stand_on_floor(spec: mujoco.MjSpec, kind: str, c: np.ndarray, R: np.ndarray, floor_z: float) -> None:
    """Hung props (prop frame: origin c [m], rotation R, world): move frame `<kind>_foot` from where the file draws
    it (the pillar's top) straight down to the floor at world height floor_z [m], world-aligned, and stretch
    `<kind>_pillar` (a capsule in that frame, from the plate up) to the top again."""
    f = spec.frame(f"{kind}_foot")
    top = c + R @ np.asarray(f.pos, dtype=float)
    foot = np.array([top[0], top[1], floor_z])
    f.pos, f.quat = list(R.T @ (foot - c)), list(quat_wxyz_from_matrix(R.T))
    g = spec.geom(f"{kind}_pillar")
    g.fromto = [*list(g.fromto)[:3], 0.0, 0.0, float(top[2] - floor_z)]


def _pos(el) -> np.ndarray:
    """[m] an element's position in its parent's frame (body, site or geom of a spec)."""
    return np.asarray(el.pos, dtype=float)


def _to_floor(geom: mujoco.MjsGeom, z: float) -> None:
    """Extend a capsule drawn up from the ground (`fromto` starting at z = 0) down to height z [m]."""
    ft = list(geom.fromto)
    geom.fromto = [ft[0], ft[1], float(z), *ft[3:]]


def _fit_wheel(spec, p: dict, drawn: dict, c, R, offset: float) -> dict:
    """Rim radius p['radius'] [m] and handle angle θ0 = p['start_angle_deg']: rim and spokes scaled from the drawn
    radius, the spokes turned by θ0 (none under the knob), the knob on the rim at θ0, the wheel's inertia that of
    a ring of its mass (m r²/2, m r²/2, m r² about its frame axes); the stand on the floor."""
    r, th0 = float(p["radius"]), math.radians(p["start_angle_deg"])
    k = r / drawn["radius"]
    for g in spec.geoms:
        if g.name.startswith(("wheel_rim", "wheel_spoke")):
            g.fromto = [k * x for x in g.fromto]
    spec.frame("wheel_spokes").alt.euler = [0.0, 0.0, float(p["start_angle_deg"])]   # degrees, as the file
    spec.body("wheel_handle").pos = [r * math.cos(th0), r * math.sin(th0), 0.0]
    b = spec.body("wheel")
    b.inertia = [0.5 * b.mass * r * r, 0.5 * b.mass * r * r, b.mass * r * r]
    _stand_on_floor(spec, "wheel", c, R, -offset)
    return {}


def _fit_lever(spec, p: dict, drawn: dict, c, R, offset: float) -> dict:
    """Arm length L = p['length'] [m]: the arm, handle and grasp site at L, the inertia of a rod of the lever's mass
    about its end (m L²/3 across the arm, the drawn value along it); joint range [min(final, rest) - overtravel,
    rest] [deg]; the stand on the floor. Returns the hinge's start angle [rad] (the rest angle)."""
    L = float(p["length"])
    spec.geom("lever_arm").fromto = [0.0, 0.0, 0.0, L, 0.0, 0.0]
    spec.geom("lever_handle").pos = [L, 0.0, 0.0]
    spec.site("lever_grasp").pos = [L, 0.0, 0.0]
    b = spec.body("lever")
    b.ipos = [0.5 * L, 0.0, 0.0]
    b.inertia = [b.inertia[0], b.mass * L * L / 3.0, b.mass * L * L / 3.0]
    rest, final = float(p["rest_angle_deg"]), float(p["final_angle_deg"])
    spec.joint("lever_hinge").range = [min(final, rest) - float(p["overtravel_deg"]), rest]   # degrees, as the file
    _stand_on_floor(spec, "lever", c, R, -offset)
    return {"initial_qpos": {"lever_hinge": math.radians(rest)}}


def _fit_gate(spec, p: dict, drawn: dict, c, R, offset: float) -> dict:
    """Ramp, landing and post on the floor (`offset` [m] below the planner's ground); the knob (and the grasp site)
    p['knob_distance'] [m] from the hinge along the closed panel, p['knob_offset'] [m] in front of it and
    p['knob_height'] [m] above the landing, the target site on the hinge's axis at the knob's height."""
    d, off, h = float(p["knob_distance"]), float(p["knob_offset"]), float(p["knob_height"])
    panel = spec.geom("gate_panel")
    reach = float(-panel.pos[1] + panel.size[1])                    # the panel's far edge from the hinge
    if not (0.1 <= d <= reach and 0.0 <= off <= 0.15 and 0.1 <= h <= 2.0 * float(panel.size[2])):
        raise ValueError(f"gate: knob_distance {d} m (0.1..{reach:.2f}), knob_offset {off} m (0..0.15), "
                         f"knob_height {h} m (0.1..{2.0 * float(panel.size[2]):.2f})")
    _floor_frames(spec, offset)
    _to_floor(spec.geom("gate_post"), -offset)
    spec.geom("gate_knob").pos = [-off, -d, h]
    spec.site("gate_grasp").pos = [-off, -d, h]
    hinge = _pos(spec.body("gate"))
    spec.site("gate_target").pos = [hinge[0], hinge[1], hinge[2] + h]
    incline = -float(spec.frame("gate_ramp_top").alt.euler[1])       # the file's pitch of the ramp [deg]
    return {"incline_deg": incline, "ramp_start": list(map(float, c)), "yaw": math.atan2(R[1, 0], R[0, 0])}


def _fit_bucket(spec, p: dict, drawn: dict, c, R, offset: float) -> dict:
    """The handle at p['handle_height'] [m] on its pegs, the pulley's inlet p['pulley_distance'] [m] further along x
    and p['pulley_height'] [m] above the handle (its outlet 10 cm further, the bucket below it, the mast beside it on
    the floor), the bucket's mass p['bucket_mass'] [kg] (inertia scaled with it); the rope as long as its path handle ->
    pulley -> bucket with the bucket standing on the floor, plus p['rope_slack'] [m]."""
    hh, d, top = float(p["handle_height"]), float(p["pulley_distance"]), float(p["handle_height"] + p["pulley_height"])
    if not (0.1 <= hh <= 1.5 and 0.2 <= d <= 3.0 and 0.05 <= p["pulley_height"] and p["bucket_mass"] > 0):
        raise ValueError(f"bucket: handle_height {hh} m (0.1..1.5), pulley_distance {d} m (0.2..3), "
                         f"pulley_height {p['pulley_height']} m (>= 0.05), bucket_mass {p['bucket_mass']} kg (> 0)")
    _floor_frames(spec, offset)
    hz = hh + offset                                         # in the *_floor frames (on the MuJoCo floor)
    spec.body("bucket_handle").pos = [0.0, 0.0, hz]
    spec.site("bucket_target").pos = [0.0, 0.0, hz]
    base_top = 2.0 * float(spec.geom("bucket_base").size[2])
    half = 0.5 * (hz - 0.015 - base_top)                     # pegs from the base up to the bar's underside
    for g in ("bucket_peg0", "bucket_peg1"):
        spec.geom(g).size = [0.01, 0.01, half]
        spec.geom(g).pos = [0.0, float(spec.geom(g).pos[1]), base_top + half]
    wheel_z = top - 0.045                                    # the rope runs over the wheel's top
    spec.site("bucket_pulley_in").pos = [d, 0.0, top]
    spec.site("bucket_pulley_out").pos = [d + 0.1, 0.0, top]
    spec.geom("bucket_pulley").pos = [d + 0.05, 0.0, wheel_z]
    spec.geom("bucket_mast").fromto = [d + 0.05, -0.2, 0.0, d + 0.05, -0.2, wheel_z]
    _to_floor(spec.geom("bucket_mast"), -offset)
    spec.geom("bucket_arm").fromto = [d + 0.05, -0.2, wheel_z, d + 0.05, 0.0, wheel_z]
    bucket = spec.body("bucket_bucket")
    bucket.pos = [d + 0.1, 0.0, float(bucket.pos[2])]
    k = float(p["bucket_mass"]) / float(bucket.mass)
    bucket.mass, bucket.inertia = float(p["bucket_mass"]), [k * x for x in bucket.inertia]
    a = np.array([0.0, 0.0, hh]) + _pos(spec.site("bucket_rope_a"))
    top_in, top_out = _pos(spec.site("bucket_pulley_in")), _pos(spec.site("bucket_pulley_out"))
    b = np.array([bucket.pos[0], bucket.pos[1], bucket.pos[2] - offset]) + _pos(spec.site("bucket_rope_b"))
    length = float(np.linalg.norm(top_in - a) + np.linalg.norm(top_out - top_in) + np.linalg.norm(b - top_out))
    spec.tendon("bucket_rope").range = [0.0, length + float(p["rope_slack"])]
    return {"bucket_mass": float(bucket.mass), "rope_length": length}


HANDLE_RISE = 0.045     # [m] the object's handle centre above its box's top (models/props/object.xml)


def _fit_object(spec, p: dict, drawn: dict, c, R, offset: float) -> dict:
    """The box as tall as puts its handle's centre at p['handle_height'] [m] above the planner's ground (its bottom
    1 mm above the MuJoCo floor), its posts and handle on its top, its mass p['object_mass'] [kg] with a solid box's
    inertia m (b² + c²) / 12."""
    hh, m = float(p["handle_height"]), float(p["object_mass"])
    half = 0.5 * (hh + offset - 0.001 - HANDLE_RISE)           # the box's half height
    if not (0.02 <= half <= 0.5 and 0.0 < m <= 20.0):
        raise ValueError(f"object: handle_height {hh} m leaves a box {2 * half:.3f} m tall (0.04..1 m), "
                         f"object_mass {m} kg (0..20)")
    _floor_frames(spec, offset)
    body = spec.body("object")
    body.pos = [0.0, 0.0, 0.001 + half]
    box = spec.geom("object_box")
    a, b = float(box.size[0]), float(box.size[1])
    box.size = [a, b, half]
    top = half + HANDLE_RISE
    for g in ("object_post0", "object_post1"):
        ft = list(spec.geom(g).fromto)
        spec.geom(g).fromto = [ft[0], ft[1], half, ft[3], ft[4], top]
    ft = list(spec.geom("object_handle").fromto)
    spec.geom("object_handle").fromto = [ft[0], ft[1], top, ft[3], ft[4], top]
    for s in ("object_grasp", "object_target"):
        spec.site(s).pos = [0.0, 0.0, top]
    h = 2.0 * half
    body.mass = m
    body.inertia = [m * ((2 * b) ** 2 + h ** 2) / 12.0, m * ((2 * a) ** 2 + h ** 2) / 12.0,
                    m * ((2 * a) ** 2 + (2 * b) ** 2) / 12.0]
    return {"object_mass": m}


_FIT: dict[str, Callable[..., dict]] = {"wheel": _fit_wheel, "lever": _fit_lever, "gate": _fit_gate,
                                        "bucket": _fit_bucket, "object": _fit_object}
_HUNG = ("wheel", "lever")      # placed at the full pose; the others stand on the ground (x, y, yaw)


def _prop_frame(pl: PropPlacement) -> tuple[np.ndarray, np.ndarray]:
    """Where the prop's file frame goes in the world: (origin [m], rotation)."""
    R = np.asarray(pl.rotation, dtype=float).reshape(3, 3)
    p = np.asarray(pl.position, dtype=float)
    if pl.kind in _HUNG:
        return p, R
    return np.array([p[0], p[1], 0.0]), rot_z(yaw_of(R))


# ---- building -------------------------------------------------------------------------------------------
def _describe(spec: mujoco.MjSpec, pl: PropPlacement, rename: Callable[[str], str], params: dict,
              fitted: dict) -> PropInfo:
    """The PropInfo of a loaded prop spec (file names, mapped by `rename`)."""
    free = [b.name for b in spec.bodies if any(j.type == mujoco.mjtJoint.mjJNT_FREE for j in b.joints)]
    grasps, exclude = [], []
    for s in spec.sites:
        if not s.name.endswith("_grasp"):
            continue
        body = s.parent
        grasps.append(GraspPoint(rename(s.name), rename(body.name), "weld" if body.name in free else "connect",
                                 pl.name))
        chain = []
        while body.name != "world" and body.joints:     # the handle and the moving bodies carrying it
            chain.insert(0, body.name)
            body = body.parent
        exclude += [rename(b) for b in chain if rename(b) not in exclude]
    hinge = f"{pl.kind}_hinge"
    return PropInfo(pl.name, pl.kind, rename(f"{pl.kind}_target"),
                    joints=[rename(hinge)] if any(j.name == hinge for j in spec.joints) else [],
                    free_bodies=[rename(b) for b in free], grasps=grasps, exclude_bodies=exclude,
                    initial_qpos={rename(j): a for j, a in fitted.pop("initial_qpos", {}).items()},
                    params={**params, **fitted})


def build_prop(scene, pl: PropPlacement) -> PropInfo:
    """Load the file of `pl.kind`, fit it to `pl.params` and the placement, attach it to `scene` (before compile)."""
    spec, drawn = _load(pl.kind)
    unknown = set(pl.params) - set(drawn)
    if unknown:
        raise ValueError(f"prop '{pl.name}' ({pl.kind}): unknown parameters {sorted(unknown)}"
                         f" (known: {sorted(drawn)})")
    params = {**drawn, **{k: float(v) for k, v in pl.params.items()}}
    c, R = _prop_frame(pl)
    fitted = _FIT[pl.kind](spec, params, drawn, c, R, scene.surface_offset)
    for g in spec.geoms:
        apply_contact_params(g, scene.contact, scene.robot.mu)

    def rename(n: str) -> str:
        return pl.name + n[len(pl.kind):] if n.startswith(pl.kind) else n

    info = _describe(spec, pl, rename, params, fitted)
    scene.attach_prop(spec, c, quat_wxyz_from_matrix(R), rename=rename, namespace=pl.name)
    return info


def build_props(scene, placements: Sequence[PropPlacement]) -> list[PropInfo]:
    """Add the props to `scene` (before compile); returns their descriptions."""
    return [build_prop(scene, pl) for pl in placements]


# ---- layouts ----------------------------------------------------------------------------------------------
TASK_PROPS = {"turn_wheel": "wheel", "pull_lever": "lever", "pull_rope": "bucket", "pick_up": "object",
              "push_gate": "gate"}


def task_placement(robot, task: str, q_start: np.ndarray | None = None, params: dict | None = None,
                   target_position=None, target_rotation=None) -> PropPlacement:
    """The prop of `task` at the task's target, sized by the task parameters named like the prop's.

    Target given (world position [m] / rotation, e.g. a trajectory's meta['task_params']): parameters are `params`
    over the task's YAML defaults, no task object involved. Else the task's default target for the robot at
    `q_start` (default standing), computed by the task (`roloma_planner.tasks`) from its resolved parameters."""
    kind = TASK_PROPS.get(task)
    if kind is None:
        raise ValueError(f"no prop for task '{task}' (known: {sorted(TASK_PROPS)})")
    params = dict(params or {})
    if target_position is None:
        from roloma_planner.tasks import get_task

        t = get_task(task)
        p = t.resolve_params({k: v for k, v in params.items() if k in t.defaults()})
        T = t.default_target(robot, robot.q_standing if q_start is None else np.asarray(q_start), p)
        pos, R = T.translation.copy(), T.rotation.copy()
    else:
        p = {**load_config(f"tasks/{task}"), **params}
        pos = np.asarray(target_position, dtype=float)
        R = np.asarray(target_rotation, dtype=float).reshape(3, 3)
    given = {k: float(p[k]) for k in prop_parameters(kind) if k in p}
    if kind in ("bucket", "object"):   # the target is the handle's rest pose: its height is the handle's
        given["handle_height"] = float(pos[2])
    return PropPlacement(kind, kind, pos, R, given)


MIN_PROP_GAP = 0.35     # [m] horizontal distance below which two hinge props would overlap


def _footprint(pl: PropPlacement) -> np.ndarray:
    """(n, 2) [m, world] points along a prop's ground footprint: a hinge prop's target; the bucket's handle, pulley
    and bucket (its file frame's x axis, `_fit_bucket`'s geometry)."""
    p = np.asarray(pl.position, dtype=float)[:2]
    if pl.kind != "bucket":
        return p[None, :]
    d = float({**prop_parameters("bucket"), **pl.params}["pulley_distance"])
    x = _prop_frame(pl)[1][:2, 0]
    return p + np.outer([0.0, 0.5 * d, d, d + 0.1], x)


def _footprint_gap(a: PropPlacement, b: PropPlacement) -> float:
    """[m] the smallest horizontal distance between the footprints of two props."""
    fa, fb = _footprint(a), _footprint(b)
    return float(np.min(np.linalg.norm(fa[:, None, :] - fb[None, :, :], axis=2)))


def default_layout(robot, task: str | None = "turn_wheel", primary: PropPlacement | None = None,
                   props: Sequence[str] = KINDS) -> list[PropPlacement]:
    """All props at stations around the origin. The prop of `task` (or `primary`) is in front of the
    robot standing at the origin; the other of wheel/lever at its own default target when that is clear of
    it (the defaults put them side by side), else at y = +2.5 m (its task's default target for a robot
    standing at (0, 2.5)); gate and
    ramp and bucket where config/facility.yaml puts them (ramp's low end at (0.6, -3) m, bucket handle at x = -2.4 m,
    pulley and bucket beyond it), object at (2.5, 2.5)."""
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
            clear = all(_footprint_gap(pl, o) > MIN_PROP_GAP for o in placements
                        if o.kind in ("wheel", "lever", "bucket", "object"))
            if not clear:
                pl.position = np.asarray(pl.position) + side
                side = side + np.array([0.0, 2.5, 0.0])
            placements.append(pl)
        elif kind in ("gate", "bucket"):
            # where config/facility.yaml puts them (the bucket's handle facing the origin, its rope running away)
            x, y, yaw = getattr(FacilitySettings.load(), kind)
            placements.append(PropPlacement(kind, kind, [x, y, 0.0], rot_z(math.radians(yaw)), {}))
        elif kind == "object":
            placements.append(PropPlacement("object", "object", [2.5, 2.5, 0.0], np.eye(3), {}))
        else:
            raise ValueError(f"unknown prop kind '{kind}' (known: {sorted(KINDS)})")
    return placements


STATION_PROPS = {"turn_wheel": "wheel", "pull_lever": "lever", "pick_up": "object"}   # placed from their stations


def facility_layout(robot, config: str | dict = "facility") -> list[PropPlacement]:
    """Every prop where config/facility.yaml puts it: wheel, lever and object at their tasks' default targets for
    the robot standing at the tasks' stations, the gate (its ramp's low end) and the bucket at their poses."""
    f = FacilitySettings.load(config)
    out = []
    for task in STATION_PROPS:
        out.append(task_placement(robot, task, q_start=robot.standing(*f.station(task))))
    for kind, (x, y, yaw) in (("gate", f.gate), ("bucket", f.bucket)):
        out.append(PropPlacement(kind, kind, [x, y, 0.0], rot_z(math.radians(yaw)), {}))
    return out


def joint_qpos_addresses(model: mujoco.MjModel, infos: Sequence[PropInfo]) -> dict[str, int]:
    """qpos address of every prop joint (hinges: their angle [rad]) in a compiled model."""
    return {j: int(model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, j)])
            for info in infos for j in info.joints}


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
            # weld: keep the current relative orientation, make the two points coincide. MuJoCo's weld holds
            # x1 + R1 relpose_pos = x2 + R2 anchor: the anchor is the grasp point on body2, relpose_pos the EE point
            # on body1 (not body2's origin in body1, which it is only for an anchor at body2's origin)
            R1 = data.xmat[self.ee_body].reshape(3, 3)
            R2 = data.xmat[g["body"]].reshape(3, 3)
            m.eq_data[g["eq"], 0:3] = a2          # anchor: the grasp point in body2
            m.eq_data[g["eq"], 3:6] = a1          # the EE point in body1
            m.eq_data[g["eq"], 6:10] = quat_wxyz_from_matrix(R1.T @ R2)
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

    def constraint_force(self, data: mujoco.MjData) -> np.ndarray | None:
        """The held grasp's constraint force (efc_force of its equality rows: 3 translational [N], then 3 rotational
        [N m] for a weld), or None when nothing is held or the rows are not in this step's constraints."""
        if self.active is None:
            return None
        eq = self.points[self.active]["eq"]
        rows = np.nonzero((data.efc_type == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (data.efc_id == eq))[0]
        return data.efc_force[rows].copy() if rows.size else None

    def residual(self, data: mujoco.MjData) -> float:
        """[m] distance between the end effector and the held grasp point (0 if none)."""
        if self.active is None:
            return 0.0
        return float(np.linalg.norm(data.site_xpos[self.points[self.active]["site"]] - data.site_xpos[self.ee_site]))
