"""Whole-body trajectories: the planner's result, its `.npz` file format and 400 Hz resampling.

File format (`Trajectory.save`, readable with plain numpy: `np.load(path)`), with n_j joints and n_f
feet (18 and 4 for the ANYmal B with the Kinova arm):
  t      (M,)          mesh-point times [s], t[0] = 0
  q      (M, 7 + n_j)  Pinocchio configuration: base position [m, world], base quaternion
                       (x, y, z, w) body->world, joint angles [rad] in Pinocchio order
  v      (M, 6 + n_j)  Pinocchio velocity: base linear and angular velocity in the base frame
                       [m/s, rad/s], joint rates [rad/s]
  tau    (N, n_j)      joint torques [N m] on interval k (zero-order hold)
  lam    (N, n_f, 3)   world-frame foot forces [N] on interval k, feet in the robot's leg order (LF LH RF RH)
  stance (N, n_f)      bool, foot in stance on interval k
  meta   ()          JSON string: task, task parameters, rate_hz, mu, tau_max, armature,
                     joint_names, feet, contact normals, footholds, solver statistics, ...
"""
from __future__ import annotations

import io
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

BASE_NQ, BASE_NV = 7, 6      # free-flyer base: position + unit quaternion, linear + angular velocity

@dataclass
class Trajectory:
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    lam: np.ndarray
    stance: np.ndarray
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.q = np.asarray(self.q, dtype=float)
        self.v = np.asarray(self.v, dtype=float)
        self.tau = np.asarray(self.tau, dtype=float)
        self.lam = np.asarray(self.lam, dtype=float)
        self.stance = np.asarray(self.stance, dtype=bool)
        M = self.t.shape[0]
        N = M - 1
        # the sizes come from the arrays: joints from tau, feet from stance (then all must agree)
        nj = self.tau.shape[1] if self.tau.ndim == 2 else 0
        nf = self.stance.shape[1] if self.stance.ndim == 2 else 0
        shapes = {"q": (M, BASE_NQ + nj), "v": (M, BASE_NV + nj), "tau": (N, nj), "lam": (N, nf, 3),
                  "stance": (N, nf)}
        for name, shape in shapes.items():
            if getattr(self, name).shape != shape:
                raise ValueError(f"trajectory field {name} has shape {getattr(self, name).shape}, "
                                 f"expected {shape} for {M} mesh points")

    @property
    def n_joints(self) -> int:
        return self.tau.shape[1]

    @property
    def n_feet(self) -> int:
        return self.stance.shape[1]

    def check_robot(self, robot) -> None:
        """ValueError unless the trajectory has the robot's numbers of joints and feet."""
        if (self.n_joints, self.n_feet) != (robot.nj, len(robot.foot_frames)):
            raise ValueError(f"the trajectory has {self.n_joints} joints and {self.n_feet} feet, the robot "
                             f"{robot.nj} and {len(robot.foot_frames)}")

    @property
    def n_intervals(self) -> int:
        return self.t.shape[0] - 1

    @property
    def h(self) -> float:
        """Interval length [s] (uniform grid)."""
        return float(self.t[1] - self.t[0])

    @property
    def duration(self) -> float:
        return float(self.t[-1] - self.t[0])

    @property
    def vdot(self) -> np.ndarray:
        """(N, 24) accelerations of the transcription: (v_{k+1} - v_k) / h."""
        return np.diff(self.v, axis=0) / self.h

    def with_hold(self, seconds: float) -> "Trajectory":
        """This trajectory followed by `seconds` [s] (rounded up to whole intervals) of holding its last knot:
        the same configuration at rest, the last interval's torques, contact forces and stance. What a robot
        that keeps its final pose is asked to do (e.g. while it is pushed), instead of a stream that ends."""
        n = int(np.ceil(max(0.0, float(seconds)) / self.h - 1e-9))
        if n == 0:
            return self
        t = np.concatenate([self.t, self.t[-1] + self.h * np.arange(1, n + 1)])
        q = np.concatenate([self.q, np.repeat(self.q[-1:], n, axis=0)])
        v = np.concatenate([self.v, np.zeros((n, self.v.shape[1]))])
        tau = np.concatenate([self.tau, np.repeat(self.tau[-1:], n, axis=0)])
        lam = np.concatenate([self.lam, np.repeat(self.lam[-1:], n, axis=0)])
        stance = np.concatenate([self.stance, np.repeat(self.stance[-1:], n, axis=0)])
        return Trajectory(t, q, v, tau, lam, stance, {**self.meta, "held_after_s": n * self.h})

    # ---- files -----------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self._write(path)
        return path

    def to_bytes(self) -> bytes:
        """The `.npz` file's contents (as `save` writes them), e.g. for a database blob."""
        buf = io.BytesIO()
        self._write(buf)
        return buf.getvalue()

    def _write(self, target) -> None:
        np.savez_compressed(target, t=self.t, q=self.q, v=self.v, tau=self.tau, lam=self.lam,
                            stance=self.stance, meta=np.array(json.dumps(self.meta, default=json_default)))

    @classmethod
    def load(cls, path: str | Path) -> "Trajectory":
        """Load a `.npz` written by `save`; ValueError with the reason if it is not one."""
        return cls._read(path, str(path))

    @classmethod
    def from_bytes(cls, data: bytes, name: str = "trajectory blob") -> "Trajectory":
        """The inverse of `to_bytes`; ValueError (naming `name`) if it is not a trajectory."""
        return cls._read(io.BytesIO(data), name)

    @classmethod
    def _read(cls, source, name: str) -> "Trajectory":
        try:
            with np.load(source, allow_pickle=False) as z:
                missing = {"t", "q", "v", "tau", "lam", "stance"} - set(z.files)
                if missing:
                    raise ValueError(f"{name}: not a roloma trajectory (missing {sorted(missing)})")
                meta = json.loads(str(z["meta"])) if "meta" in z.files else {}
                return cls(z["t"], z["q"], z["v"], z["tau"], z["lam"], z["stance"], meta)
        except (OSError, json.JSONDecodeError) as e:
            raise ValueError(f"{name}: cannot read trajectory: {e}") from None

    # ---- controller references -----------------------------------------------------------------
    def resample(self, rate_hz: float = 400.0) -> dict[str, np.ndarray]:
        """Joint references at `rate_hz` consistent with the transcription.

        Semi-implicit Euler moves q linearly from q_k to q_{k+1} on interval k, the velocity changes
        with the constant acceleration (v_{k+1} - v_k)/h and τ_k is held; so positions and
        velocities are interpolated linearly and torques are zero-order held. Returns dict with
        t (S,), q_joints (S, 18), v_joints (S, 18), tau (S, 18), q (S, 25) (base linearly
        interpolated, quaternion normalised), and the interval index `k` (S,).
        """
        n = int(np.floor(self.duration * rate_hz + 1e-9)) + 1
        ts = np.arange(n) / rate_hz
        k = np.clip(np.floor((ts - self.t[0]) / self.h + 1e-9).astype(int), 0, self.n_intervals - 1)
        s = ((ts - self.t[k]) / self.h)[:, None]
        q_next = self.q[k + 1].copy()
        flip = np.sum(self.q[k, 3:7] * q_next[:, 3:7], axis=1) < 0   # same hemisphere
        q_next[flip, 3:7] *= -1
        q = (1 - s) * self.q[k] + s * q_next
        q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
        v = (1 - s) * self.v[k] + s * self.v[k + 1]
        return {"t": ts, "q": q, "q_joints": q[:, 7:], "v_joints": v[:, 6:], "v": v,
                "tau": self.tau[k], "k": k}


def json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def smooth_step(s):
    """Quintic 0 -> 1 on s in [0, 1] (clipped) and its slope d/ds: zero velocity and acceleration at both
    ends. s: a float or an array; returns (value, slope) of the same shape."""
    s = np.clip(s, 0.0, 1.0)
    return s ** 3 * (10 - 15 * s + 6 * s * s), 30 * s * s * (1 - s) ** 2
