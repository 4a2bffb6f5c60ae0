"""The robot's transform tree from its configuration, for /tf and /tf_static (Pinocchio; no ROS).

Frames are the URDF's links (Pinocchio BODY frames) plus `world`. Each link's transform is relative to
its URDF parent link: world -> base from the base pose, every other link through its joint. Links behind
fixed joints never move relative to their parent (`static`, published once on /tf_static); the others
(`moving`) change with the joint angles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

WORLD = "world"


@dataclass
class Transform:
    """parent -> child: child's origin and orientation in the parent frame; quaternion (x, y, z, w)."""

    parent: str
    child: str
    translation: np.ndarray
    quaternion: np.ndarray


class TfTree:
    def __init__(self, robot, q_ref: np.ndarray | None = None):
        self.robot = robot
        m = robot.model
        self.model, self.data = m, m.createData()
        bodies = [i for i, f in enumerate(m.frames) if f.type == pin.FrameType.BODY]
        self.root = next(i for i in bodies if m.frames[m.frames[i].parentFrame].name == "root_joint")
        self.links: list[tuple[int, int, bool]] = []       # (parent body, child body, static)
        for i in bodies:
            if i == self.root:
                continue
            joint_frame = m.frames[i].parentFrame
            parent = m.frames[joint_frame].parentFrame
            while m.frames[parent].type != pin.FrameType.BODY:          # (a chain of fixed joints)
                parent = m.frames[parent].parentFrame
            self.links.append((parent, i, m.frames[joint_frame].type == pin.FrameType.FIXED_JOINT))
        self.link_names = [m.frames[i].name for i in bodies]
        self._static = self._transforms(robot.q_standing if q_ref is None else q_ref, static=True)

    def _transforms(self, q: np.ndarray, static: bool) -> list[Transform]:
        m, d = self.model, self.data
        pin.framesForwardKinematics(m, d, np.asarray(q, dtype=float))
        out = []
        for p, c, is_static in self.links:
            if is_static != static:
                continue
            T = d.oMf[p].actInv(d.oMf[c])
            out.append(Transform(m.frames[p].name, m.frames[c].name, T.translation.copy(),
                                 pin.Quaternion(T.rotation).coeffs().copy()))
        return out

    def static(self) -> list[Transform]:
        """Links behind fixed joints (constant)."""
        return list(self._static)

    def moving(self, q: np.ndarray) -> list[Transform]:
        """world -> base and every link behind a moving joint, at configuration q (25, Pinocchio)."""
        q = np.asarray(q, dtype=float)
        base = Transform(WORLD, self.model.frames[self.root].name, q[:3].copy(), q[3:7] / np.linalg.norm(q[3:7]))
        return [base] + self._transforms(q, static=False)
