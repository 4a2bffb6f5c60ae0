"""Teleop walking: a simple trot that turns a joystick command into joint references (pure logic).

Physical by construction: the gait only produces joint references (position, velocity, feed-forward
torque) for the same joint controller the planned motions use; the simulator applies joint torques only
and never sets the base pose.

How it works (per control tick, from the measured state q, v):
- The command (vx, vy forward/left [m/s], yaw rate [rad/s]) is rate limited.
- Feet are planned in the *horizontal frame* (yaw only, origin at the base) around a nominal stance:
  the standing footprint shifted under the centre of mass (the parked arm puts it ~5 cm ahead of the
  base origin; a trot's diagonal support lines cross at the footprint centre). Stance feet move
  backwards at the commanded velocity (feet fixed on the ground, base moving forwards) at height
  -base_height. Swing feet follow a smooth arc with `step_height` from lift-off to a Raibert touchdown
  point: nominal + v_cmd T_stance / 2 + k_velocity (v - v_cmd), with v the measured base velocity. Turning rotates
  the feet about the footprint's centre (under the centre of mass), not the base origin 5 cm behind it: turning in
  place about the base origin swung the centre of mass round and, on the ramp, walked the robot 1-3 m off it.
- Terrain (`roloma_planner.model.terrain.Terrain`, default flat ground): each foot's height is the surface's under
  it (stance: under its foothold; swing: under its current point, plus the arc). The desired base pose follows the
  terrain under the nominal footprint: a plane fitted through its four heights gives the base's height
  (base_height above it) and its pitch and roll (the base parallel to the plane). The targets are the feet relative
  to that desired base, in its (tilted) frame; on flat ground a level base at base_height, so the legs' joint
  stiffness also restores roll and pitch. Attitude feedback (`k_attitude`) strengthens that: the feet are placed
  for a base turned past the desired one by k_attitude times the measured roll/pitch error. Without it the trot
  turning in place on the 8° ramp rolled downhill, its hind feet landed later each step, and it fell.
- Leg inverse kinematics: Newton steps with Pinocchio's foot Jacobians (base at identity), warm-started.
- Feed-forward torques: gravity of the whole robot at the measured configuration, balanced by the
  stance feet (least-squares forces) — `static_torques_forces`-style.
- Trot: diagonal pairs (LF, RH) and (RF, LH) half a period apart, stance fraction `duty`; stepping stops
  (in an all-stance window) after `stop_after` s of zero command and restarts with the next command.
- `activate()` starts from the joint controller's current reference and blends the feet (in the
  horizontal frame) to the walking stance and the arm to its parked pose, so switching from an
  autonomous motion to teleop never jumps; commands are held back until the blend is done.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from roloma_planner.model.geometry import quaternion_yaw, rot_z, yaw_of
from roloma_planner.model.terrain import Terrain
from roloma_planner.trajectory import smooth_step
from roloma_sim.control.controller import Reference
from roloma_sim.control.settings import Gait, Joystick

TROT_OFFSETS = {"LF": 0.0, "RH": 0.0, "RF": 0.5, "LH": 0.5}


@dataclass
class Command:
    """Base velocity command in the horizontal (yaw) frame: forward, left [m/s], yaw rate [rad/s]."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw_rate], dtype=float)

    def is_zero(self, eps: float = 1e-3) -> bool:
        return bool(np.all(np.abs(self.as_array()) < eps))


def joy_to_command(axes, joystick: Joystick) -> Command:
    """sensor_msgs/Joy axes -> Command with the axis mapping, scales and deadband of config/controller.yaml."""
    axes = list(axes or [])
    db = float(joystick.deadband)
    out = {}
    for key in ("vx", "vy", "yaw_rate"):
        m = joystick.axes.get(key)
        val = 0.0
        if m is not None and 0 <= m.axis < len(axes):
            a = float(axes[m.axis])
            if not math.isfinite(a):
                a = 0.0
            a = max(-1.0, min(1.0, a))
            a = 0.0 if abs(a) < db else math.copysign((abs(a) - db) / (1.0 - db), a) if db < 1 else 0.0
            val = m.scale * a
        out[key] = val
    return Command(**out)


class TeleopGait:
    """Trot generator producing `Reference`s for the joint controller (18 joints, robot order)."""

    def __init__(self, robot, config: Gait, transition_speed: float, terrain: Terrain | None = None):
        """config: config/controller.yaml `gait` (checked settings); transition_speed [rad/s]: of the
        blends into and out of the walking stance; terrain: what the feet walk on (default flat ground)."""
        cfg = config
        self.robot = robot
        self.terrain = Terrain.flat() if terrain is None else terrain
        self.period = cfg.period
        self.duty = cfg.duty
        self.step_height = cfg.step_height
        self.k_velocity = cfg.k_velocity
        self.k_attitude = cfg.k_attitude
        self.max_accel = cfg.max_accel
        self.stop_after = cfg.stop_after
        self.ik_iterations = cfg.ik_iterations
        self.transition_speed = float(transition_speed)
        self.model = robot.model
        self.data = robot.model.createData()
        self.foot_ids = [robot.frame_id(f) for f in robot.foot_frames]
        self.leg_idx = [np.array(robot.leg_joint_indices(leg)) for leg in robot.legs]
        self.arm_idx = np.array(robot.arm_joint_indices)
        self.offsets = np.array([TROT_OFFSETS.get(leg, 0.0) for leg in robot.legs])
        # nominal stance in the horizontal frame: the standing footprint
        qs = robot.q_standing
        feet = robot.foot_positions(qs)
        self.p_nom = feet - qs[:3]
        self.p_nom[:, 1] += np.sign(self.p_nom[:, 1]) * cfg.stance_width_extra
        # centre the footprint under the centre of mass (arm parked): a trot's diagonal support lines
        # cross at the footprint centre, so an offset CoM would topple the robot at every step
        q_walk = qs.copy()
        q_walk[7:] = robot.q_arm_parked
        com = pin.centerOfMass(robot.model, robot.model.createData(), q_walk) - qs[:3]
        self.com_offset = np.array([com[0], com[1], 0.0]) if cfg.centre_on_com else np.zeros(3)
        self.p_nom += self.com_offset
        bh = cfg.base_height
        self.base_height = float(-self.p_nom[:, 2].mean() if bh is None else bh)
        self.p_nom[:, 2] = -self.base_height
        # least squares z = a + b x + c y through the nominal footprint (horizontal frame): (a, b, c) = fit @ z
        self._plane_fit = np.linalg.pinv(np.column_stack([np.ones(len(self.p_nom)), self.p_nom[:, :2]]))
        self._ik_damping = 1e-4 * np.eye(3)     # added to JᵀJ in the legs' Gauss-Newton steps
        self.q_parked = np.asarray(robot.q_arm_parked, dtype=float)
        self.reset()

    # ---- state -------------------------------------------------------------------------------------------
    def reset(self) -> None:
        self.active = False
        self.phase = 0.0
        self.stepping = False
        self.cmd = np.zeros(3)
        self.zero_since = 0.0
        self.t_prev: float | None = None
        self.p_h = self.p_nom.copy()           # feet in the horizontal frame
        self.p_lo = self.p_nom.copy()          # lift-off positions
        self.swing = np.zeros(4, dtype=bool)
        self.arc = np.zeros(4)                 # [m] swing feet's height above the surface under them
        self.q_ik = self.robot.q_standing[7:].copy()
        self._ik_key = None                   # (feet, arm) targets of q_ik when it is a converged solution
        self.ik_converged = False
        self.q_prev: np.ndarray | None = None
        self.v_filt = np.zeros(len(self.robot.joint_names))
        self.blend: dict | None = None
        self.stance_mask = np.ones(4, dtype=bool)

    def activate(self, t: float, q: np.ndarray, q_ref: np.ndarray) -> None:
        """Take over from the joint reference `q_ref` (18) at time t with the robot at q (25)."""
        self.reset()
        self.active = True
        self.t_prev = t
        q_ref = np.asarray(q_ref, dtype=float)
        self.q_ik = q_ref.copy()
        self._ik_key = None
        p0 = self._fk_feet(q_ref)           # feet in the base frame (= desired horizontal frame)
        dist = float(np.max(np.linalg.norm(p0 - self.p_nom, axis=1)))
        dq_arm = float(np.max(np.abs(self.q_parked[self.arm_idx] - q_ref[self.arm_idx])))
        T_feet = max(0.5, dist / 0.08)
        T_arm = max(0.5, 1.875 * dq_arm / max(self.transition_speed, 1e-6))
        self.blend = {"t0": t, "Tf": T_feet, "Ta": T_arm, "p0": p0, "arm0": q_ref[self.arm_idx].copy()}
        self.p_h = p0.copy()
        self.q_prev = q_ref.copy()

    def deactivate(self) -> None:
        self.active = False

    @property
    def busy(self) -> bool:
        """Still blending into the walking stance (commands are held back)."""
        return self.blend is not None

    # ---- kinematics ------------------------------------------------------------------------------------------
    def _q_full(self, q18: np.ndarray) -> np.ndarray:
        return np.concatenate([[0, 0, 0, 0, 0, 0, 1.0], q18])

    def _fk_feet(self, q18: np.ndarray) -> np.ndarray:
        m, d = self.model, self.data
        pin.forwardKinematics(m, d, self._q_full(q18))
        return np.array([pin.updateFramePlacement(m, d, f).translation.copy() for f in self.foot_ids])

    def ik(self, p_b: np.ndarray, q_guess: np.ndarray) -> np.ndarray:
        """Leg joints putting the feet at base-frame positions p_b (4, 3) [m]; arm joints copied from q_guess.
        Damped Gauss-Newton per leg (its 3 joints), each step at most 0.3 rad per joint; the legs' 3 x 3 systems are
        solved together."""
        m, d = self.model, self.data
        q18 = np.asarray(q_guess, dtype=float).copy()
        self.ik_converged = False
        for _ in range(self.ik_iterations):
            pin.computeJointJacobians(m, d, self._q_full(q18))
            pin.updateFramePlacements(m, d)
            err = p_b - np.array([d.oMf[fid].translation for fid in self.foot_ids])
            legs = np.flatnonzero(np.abs(err).sum(axis=1) >= 1e-6)
            if not len(legs):
                self.ik_converged = True
                break
            J = np.array([pin.getFrameJacobian(m, d, self.foot_ids[i], pin.LOCAL_WORLD_ALIGNED)[:3, 6 + self.leg_idx[i]]
                          for i in legs])                                       # (k, 3, 3)
            Jt = J.transpose(0, 2, 1)
            dq = np.linalg.solve(Jt @ J + self._ik_damping, (Jt @ err[legs, :, None]))[..., 0]
            dq *= np.minimum(1.0, 0.3 / np.maximum(np.abs(dq).max(axis=1, keepdims=True), 1e-300))
            for row, i in enumerate(legs):
                q18[self.leg_idx[i]] += dq[row]
        return q18

    def feedforward(self, q: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """Joint torques (18) balancing gravity at the measured configuration q (25) on the stance feet."""
        m, d = self.model, self.data
        g = pin.computeGeneralizedGravity(m, d, q)
        feet = [i for i in range(4) if stance[i]]
        if not feet:
            return g[6:].copy()
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        Jc = np.vstack([pin.getFrameJacobian(m, d, self.foot_ids[i], pin.LOCAL_WORLD_ALIGNED)[:3] for i in feet])
        A = Jc[:, :6].T                              # (6, 3 nf): base rows
        # minimum-norm foot forces balancing the base rows of gravity (regularised: 2 feet are singular)
        sol = A.T @ np.linalg.solve(A @ A.T + 1e-6 * np.eye(6), g[:6])
        return g[6:] - Jc[:, 6:].T @ sol

    # ---- the tick ---------------------------------------------------------------------------------------------
    def update(self, t: float, q: np.ndarray, v: np.ndarray, command: Command | None) -> Reference:
        """Joint reference at time t for the measured state q (25), v (24) and the joystick command."""
        if not self.active:
            raise RuntimeError("TeleopGait.update before activate()")
        dt = 0.0 if self.t_prev is None else max(0.0, t - self.t_prev)
        self.t_prev = t
        want = np.zeros(3) if (command is None or self.busy) else command.as_array()
        Rb = pin.Quaternion(np.asarray(q[3:7])).toRotationMatrix()
        yaw = yaw_of(Rb)
        Rh = rot_z(yaw).T @ Rb                  # base -> horizontal frame
        v_h = Rh @ np.asarray(v[:3])          # measured base velocity, horizontal frame
        step = self.max_accel * dt
        self.cmd = self.cmd + np.clip(want - self.cmd, -step, step)

        arm_q = self.q_parked[self.arm_idx].copy()
        if self.blend is not None:
            b = self.blend
            sf, _ = smooth_step((t - b["t0"]) / b["Tf"])
            sa, _ = smooth_step((t - b["t0"]) / b["Ta"])
            self.p_h = self.p_nom.copy()
            self.swing[:] = False
            self.arc[:] = 0.0
            p_b = b["p0"] + sf * (self.terrain_targets(q) - b["p0"])     # from the last reference's feet
            arm_q = b["arm0"] + sa * (self.q_parked[self.arm_idx] - b["arm0"])
            if t - b["t0"] >= max(b["Tf"], b["Ta"]):
                self.blend = None
        else:
            self._advance(dt, v_h, want)
            # the feet relative to the base pose the terrain asks for, in that base's frame; the joint PD then
            # also restores the attitude (the legs' stiffness acts on roll and pitch)
            p_b = self.terrain_targets(q)
        key = (p_b.tobytes(), arm_q.tobytes())
        if key == self._ik_key:                 # standing still: the same feet and arm, the same solution
            q_ref = self.q_ik.copy()
        else:
            q_ref = self.q_ik.copy()
            q_ref[self.arm_idx] = arm_q
            q_ref = self.ik(p_b, q_ref)
            self.q_ik = q_ref
            self._ik_key = key if self.ik_converged else None     # reuse only a converged solution
        if self.q_prev is None or dt <= 0:
            v_ref = np.zeros_like(q_ref)
        else:
            v_ref = (q_ref - self.q_prev) / dt
        self.v_filt = 0.5 * self.v_filt + 0.5 * v_ref
        self.q_prev = q_ref.copy()
        self.stance_mask = ~self.swing
        ff = self.feedforward(np.asarray(q, dtype=float), self.stance_mask)
        return Reference(q_ref, self.v_filt.copy(), ff, stamp=t, trajectory_id="teleop")

    def terrain_targets(self, q: np.ndarray) -> np.ndarray:
        """(4, 3) foot targets [m] in the desired base frame: the feet's horizontal-frame xy (p_h) at the surface's
        height under each (plus its swing arc), relative to the desired base pose, a plane through the terrain's
        heights under the nominal footprint: base_height above it, parallel to it; with `k_attitude` that base is turned
        further by k_attitude times the measured roll/pitch error. q: measured (25), for the base's world position,
        heading and attitude."""
        Rz = rot_z(quaternion_yaw(*(float(c) for c in q[3:7])))
        base = np.asarray(q[:3], dtype=float)
        terrain = self.terrain
        if terrain.is_flat:
            z_feet = np.full(4, terrain.ground_height)
            a, slope = terrain.ground_height, np.zeros(2)
        else:
            # the feet's points, then the nominal footprint's, in the world
            z = terrain.under_feet(base[:2] + np.vstack([self.p_h[:, :2], self.p_nom[:, :2]]) @ Rz[:2, :2].T)[0]
            z_feet = z[:4]
            a, *slope = self._plane_fit @ z[4:]
            slope = np.asarray(slope)
        n = np.array([-slope[0], -slope[1], 1.0])
        n /= np.linalg.norm(n)
        x_b = np.array([1.0, 0.0, slope[0]]) / math.hypot(1.0, slope[0])
        y_b = np.array([n[1] * x_b[2] - n[2] * x_b[1],          # n x x_b (np.cross costs more than the rest here)
                        n[2] * x_b[0] - n[0] * x_b[2],
                        n[0] * x_b[1] - n[1] * x_b[0]])
        R_tilt = np.column_stack([x_b, y_b, n])                 # desired base frame in the horizontal frame
        z_base = a + self.base_height / n[2]
        feet = np.column_stack([self.p_h[:, :2], z_feet + self.arc - z_base])
        if self.k_attitude:
            # attitude feedback: the feet are placed for a base turned past the desired one by k_attitude times
            # the measured roll/pitch error, so the legs' joint stiffness pushes the base back harder than it alone
            # would (a trot's diagonal support holds no roll by itself: on a slope, turning, the base rolled
            # downhill and the late-landing feet let it fall)
            Rb = pin.Quaternion(np.asarray(q[3:7], dtype=float)).toRotationMatrix()
            err = pin.log3(R_tilt @ (Rz.T @ Rb).T)              # [rad] desired ∘ measured⁻¹, horizontal frame
            err[2] = 0.0                                         # heading is the operator's
            R_tilt = pin.exp3(self.k_attitude * err) @ R_tilt
        return feet @ R_tilt                                    # = (R_tiltᵀ f)ᵀ per foot

    def _advance(self, dt: float, v_h: np.ndarray, want: np.ndarray) -> None:
        cmd = self.cmd
        moving = not (np.all(np.abs(cmd) < 1e-3) and np.all(np.abs(want) < 1e-3))
        if moving:
            self.zero_since = 0.0
        else:
            self.zero_since += dt
        if not self.stepping and moving:
            self.stepping = True
        if self.stepping:
            self.phase = (self.phase + dt / self.period) % 1.0
            all_stance = (self.phase % 0.5) < (self.duty - 0.5)
            if not moving and self.zero_since > self.stop_after and all_stance:
                self.stepping = False
        vxy = np.array([cmd[0], cmd[1], 0.0])
        w = cmd[2]
        T_st = self.duty * self.period
        for i in range(4):
            ph = (self.phase + self.offsets[i]) % 1.0
            sw = self.stepping and ph >= self.duty
            if sw and not self.swing[i]:
                self.p_lo[i] = self.p_h[i].copy()
            if not sw:
                # stance: the foot moves backwards relative to the base
                p = self.p_h[i] - self.com_offset                       # turning about the footprint's centre
                self.p_h[i, 0] -= (vxy[0] - w * p[1]) * dt              # v + w z x p
                self.p_h[i, 1] -= (vxy[1] + w * p[0]) * dt
                self.p_h[i, 2] = -self.base_height
                self.arc[i] = 0.0
            else:
                s = (ph - self.duty) / (1.0 - self.duty)
                c = self.com_offset
                target = c + rot_z(0.5 * w * T_st) @ (self.p_nom[i] - c) + vxy * 0.5 * T_st
                target[:2] += self.k_velocity * (v_h[:2] - vxy[:2])
                target[2] = -self.base_height
                ss, _ = smooth_step(min(1.0, s * 1.15))
                xy = self.p_lo[i, :2] + ss * (target[:2] - self.p_lo[i, :2])
                self.arc[i] = self.step_height * 64.0 * (s * (1 - s)) ** 3
                self.p_h[i] = np.array([xy[0], xy[1], -self.base_height + self.arc[i]])
            self.swing[i] = sw
