"""The robot description: the one place that knows joints, frames and limits.

Conventions (used everywhere in roloma):
- Configuration `q` (25): Pinocchio's free-flyer convention, base position [m] in the world frame,
  base quaternion (x, y, z, w) body->world, then the 18 joints in Pinocchio order
  (LF, LH, RF, RH legs x HAA/HFE/KFE, then arm joints 1..6).
- Velocity `v` (24): base linear and angular velocity both expressed in the base frame
  (Pinocchio's free-flyer convention), then the 18 joint rates [rad/s].
- World frame: z up, planner ground at z = 0 through the foot frames (the point contacts).
- Feet and contact forces are ordered LF, LH, RF, RH (`RobotDescription.legs`).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from roloma_planner.schema import ConfigFile


def _cmeel_share(package: str) -> Path:
    """`<site-packages>/cmeel.prefix/share/<package>` of an installed cmeel wheel."""
    import site
    import sysconfig

    candidates = [Path(sysconfig.get_paths()["purelib"])] + [Path(p) for p in site.getsitepackages()]
    for sp in candidates:
        d = sp / "cmeel.prefix" / "share" / package
        if d.is_dir():
            return d
    raise FileNotFoundError(f"cmeel package '{package}' not found under {candidates}")


@dataclass(eq=False)   # hashed by identity: one description per loaded config
class RobotDescription:
    """Pinocchio model of the robot plus the names and limits roloma needs.

    Arrays indexed by actuated joint have 18 entries in Pinocchio order (`joint_names`).
    Units: rad, rad/s, N m, kg m^2, m.
    """

    model: pin.Model
    urdf_path: Path
    srdf_path: Path
    legs: tuple[str, ...]                 # ("LF", "LH", "RF", "RH")
    foot_frames: tuple[str, ...]          # one per leg, same order
    leg_joints: dict[str, tuple[str, ...]]
    arm_joints: tuple[str, ...]
    ee_frame: str
    joint_names: tuple[str, ...]          # 18 actuated joints, Pinocchio order
    q_lower: np.ndarray                   # (18,) joint position limits
    q_upper: np.ndarray
    v_max: np.ndarray                     # (18,) |joint velocity| limits
    tau_max: np.ndarray                   # (18,) |joint torque| limits
    armature: np.ndarray                  # (18,) reflected rotor inertia
    q_standing: np.ndarray                # (25,) reference standing pose, feet at z = 0
    q_arm_parked: np.ndarray              # (18,) teleop pose: legs standing, arm parked
    foot_radius: float
    mu: float
    config: dict = field(repr=False, default_factory=dict)

    # ---- sizes -----------------------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def nj(self) -> int:
        return len(self.joint_names)

    @property
    def n_base(self) -> int:
        """Velocity entries of the floating base (6: linear and angular)."""
        return self.model.nv - self.nj

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(self.model.inertias[i].mass for i in range(self.model.njoints)))

    @property
    def gravity(self) -> float:
        """Magnitude of the model's gravity [m/s²] (Pinocchio `model.gravity`)."""
        return float(np.linalg.norm(self.model.gravity.linear))

    @property
    def weight(self) -> float:
        """m g [N]: total mass times the model's gravity."""
        return self.mass * self.gravity

    # ---- lookups ---------------------------------------------------------------------------------
    def frame_id(self, name: str) -> int:
        """Pinocchio frame id; ValueError listing close names if unknown."""
        if not self.model.existFrame(name):
            close = [f.name for f in self.model.frames if name.lower() in f.name.lower()][:8]
            raise ValueError(f"unknown frame '{name}'" + (f"; did you mean one of {close}?" if close else ""))
        return self.model.getFrameId(name)

    def joint_index(self, name: str) -> int:
        """Index 0..17 of an actuated joint in the `joint_names` order."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ValueError(f"unknown joint '{name}'; joints are {self.joint_names}") from None

    def leg_joint_indices(self, leg: str) -> list[int]:
        return [self.joint_index(j) for j in self.leg_joints[leg]]

    @property
    def arm_joint_indices(self) -> list[int]:
        return [self.joint_index(j) for j in self.arm_joints]

    def foot_positions(self, q: np.ndarray) -> np.ndarray:
        """(4, 3) world positions of the feet at configuration q (Pinocchio convention)."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return np.array([data.oMf[self.frame_id(f)].translation for f in self.foot_frames])

    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, q)
        return data.oMf[self.frame_id(frame)].copy()

    def standing(self, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """The standing configuration moved to (x, y) [m] and rotated by yaw [rad] about z."""
        q = self.q_standing.copy()
        q[0] += x
        q[1] += y
        quat = pin.Quaternion(pin.utils.rpyToMatrix(0.0, 0.0, yaw))
        q[3:7] = quat.coeffs()
        return q

    def standing_on(self, terrain, x: float = 0.0, y: float = 0.0, yaw: float = 0.0) -> np.ndarray:
        """The standing configuration with the base at (x, y) [m] and heading yaw [rad] on `terrain`
        (`roloma_planner.model.terrain.Terrain`): the base tilted with the surface under it, at the standing height
        above it along its normal; each foot straight below its standing position put on the surface under it (leg inverse
        kinematics). ValueError if a foot cannot reach the surface within 1 mm."""
        q = self.q_standing.copy()
        feet_b = self.foot_positions(q) - q[:3]                    # standing feet, base frame (base level)
        height = -float(feet_b[:, 2].mean())
        z, n = terrain.surface(float(x), float(y))
        sx, sy = x - height * n[0], y - height * n[1]               # the surface point below the base along n
        z, n = terrain.surface(float(sx), float(sy))
        heading = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        xb = heading - (heading @ n) * n
        xb /= np.linalg.norm(xb)
        R = np.column_stack([xb, np.cross(n, xb), n])
        q[:3] = np.array([sx, sy, z]) + height * n
        q[3:7] = pin.Quaternion(R).coeffs()
        targets = q[:3] + feet_b @ R.T
        targets[:, 2] = terrain.under_feet(targets)[0]
        m, d = self.model, self.model.createData()
        fids = [self.frame_id(f) for f in self.foot_frames]
        for _ in range(50):
            pin.computeJointJacobians(m, d, q)
            pin.updateFramePlacements(m, d)
            err = [targets[i] - d.oMf[f].translation for i, f in enumerate(fids)]
            if max(np.linalg.norm(e) for e in err) < 1e-9:
                break
            for i, (leg, f) in enumerate(zip(self.legs, fids)):
                idx = 6 + np.array(self.leg_joint_indices(leg))
                J = pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED)[:3, idx]
                q[1 + idx] += np.linalg.solve(J.T @ J + 1e-9 * np.eye(3), J.T @ err[i])
        miss = np.max(np.linalg.norm(self.foot_positions(q) - targets, axis=1))
        if miss > 1e-3:
            raise ValueError(f"standing at ({x:.2f}, {y:.2f}) on the terrain: a foot misses its surface by "
                             f"{100 * miss:.1f} cm")
        return q

    def random_configuration(self, rng: np.random.Generator, joint_spread: float = 0.5) -> np.ndarray:
        """A random q near the standing pose with a random base orientation (for tests)."""
        q = self.q_standing.copy()
        q[:3] += rng.uniform(-0.5, 0.5, 3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] += rng.uniform(-joint_spread, joint_spread, self.nj)
        return q


# ---- config/robot.yaml: its schema (the YAML holds every value) ------------------------------------------
@dataclass(frozen=True)
class UrdfSource:
    package: str                   # resolved under <site-packages>/cmeel.prefix/share/
    path: str                      # the URDF, relative to the package's share folder
    srdf: str
    reference_configuration: str   # an SRDF group state: the standing pose


@dataclass(frozen=True)
class LegSettings:
    foot: str                      # the foot's frame
    joints: list[str]              # hip abduction, hip flexion, knee (URDF names)


@dataclass(frozen=True)
class ArmSettings:
    joints: list[str]
    end_effector: str              # the gripper frame


@dataclass(frozen=True)
class Armature:
    legs: float                    # [kg m^2] every leg joint
    arm: list[float]               # [kg m^2] per arm joint


@dataclass(frozen=True)
class Planning:
    base_height: list[float]       # [m] bounds of the base height above the ground in plans


@dataclass(frozen=True)
class ContactSettings:
    foot_radius: float             # [m] MuJoCo's foot sphere, centred on the foot frame
    mu: float                      # default friction coefficient of the ground


@dataclass(frozen=True)
class RobotSettings(ConfigFile):
    """config/robot.yaml."""

    FILE = "robot"

    urdf: UrdfSource
    legs: dict[str, LegSettings]   # in the order used for feet, forces and stance arrays
    arm: ArmSettings
    armature: Armature
    leg_limits: dict[str, dict[str, list[float]]]   # front / hind: joint suffix -> [lower, upper] [rad]
    planning: Planning
    arm_parked: list[float]        # [rad] arm joints of the teleop (walking) pose
    contact: ContactSettings



def _resolve(model: pin.Model, st: RobotSettings, cfg: dict) -> RobotDescription:
    """The description of `model` with the joints, frames, limits and armature of robot.yaml (`st`)."""
    legs = tuple(st.legs)
    joint_names = tuple(model.names[i] for i in range(2, model.njoints))  # skip universe, root_joint
    expected = [j for leg in legs for j in st.legs[leg].joints] + list(st.arm.joints)
    if sorted(expected) != sorted(joint_names):
        raise ValueError(f"config/robot.yaml joints {expected} do not match the URDF's {joint_names}")
    idx_v = [model.joints[model.getJointId(n)].idx_v for n in joint_names]
    idx_q = [model.joints[model.getJointId(n)].idx_q for n in joint_names]
    for leg in legs:
        side = st.leg_limits.get("front" if leg.endswith("F") else "hind", {})
        for j in st.legs[leg].joints:
            lim = side.get(j.split("_")[-1])
            if lim is not None:
                iq = model.joints[model.getJointId(j)].idx_q
                model.lowerPositionLimit[iq], model.upperPositionLimit[iq] = float(lim[0]), float(lim[1])
    armature = np.zeros(len(joint_names))
    for leg in legs:
        for j in st.legs[leg].joints:
            armature[joint_names.index(j)] = st.armature.legs
    for j, a in zip(st.arm.joints, st.armature.arm):
        armature[joint_names.index(j)] = float(a)
    model.armature[np.array(idx_v)] = armature
    return RobotDescription(
        model=model, urdf_path=Path(), srdf_path=Path(), legs=legs,
        foot_frames=tuple(st.legs[leg].foot for leg in legs),
        leg_joints={leg: tuple(st.legs[leg].joints) for leg in legs},
        arm_joints=tuple(st.arm.joints), ee_frame=st.arm.end_effector,
        joint_names=joint_names,
        q_lower=model.lowerPositionLimit[idx_q].copy(), q_upper=model.upperPositionLimit[idx_q].copy(),
        v_max=model.velocityLimit[idx_v].copy(), tau_max=model.effortLimit[idx_v].copy(),
        armature=armature, q_standing=np.zeros(model.nq), q_arm_parked=np.zeros(len(joint_names)),
        foot_radius=st.contact.foot_radius, mu=st.contact.mu, config=cfg,
    )


@lru_cache(maxsize=4)
def load_robot(config: str = "robot") -> RobotDescription:
    """Build the robot description from `config/<config>.yaml` (cached; treat as read-only)."""
    st = RobotSettings.load(config)
    cfg = dataclasses.asdict(st)          # (also kept on the description as `config`)
    share = _cmeel_share(st.urdf.package)
    urdf = share / st.urdf.path
    srdf = share / st.urdf.srdf
    model = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    rd = _resolve(model, st, cfg)
    rd.urdf_path, rd.srdf_path = urdf, srdf
    pin.loadReferenceConfigurations(model, str(srdf), False)
    q = model.referenceConfigurations[st.urdf.reference_configuration].copy()
    q[2] -= rd.foot_positions(q)[:, 2].mean()      # feet on the planner ground z = 0
    rd.q_standing = q
    parked = q[7:].copy()
    parked[rd.arm_joint_indices] = np.asarray(st.arm_parked, dtype=float)
    rd.q_arm_parked = parked
    return rd
