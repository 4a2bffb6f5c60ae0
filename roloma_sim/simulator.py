"""The simulated robot as a hardware interface plus its controller loop (no ROS).

Pieces (like ros2_control):
- hardware: MuJoCo (`Scene` + props) stepped at `physics_rate_hz` (1 kHz default); state out in
  Pinocchio convention (q 25, v 24), prop joint angles, motion-capture poses; torques in (`data.ctrl`).
- controller: `roloma_sim.control.controller.JointController` (PD + feed-forward) at `control_rate_hz` (400 Hz);
  torques are held (zero-order) between its ticks. With a non-integer ratio (1 kHz / 400 Hz) a tick runs
  at the first physics step at or after its nominal time (jitter < one physics step).
- reference sources: external samples (`submit_reference`, e.g. from ROS or `TrajectoryStreamer`)
  in autonomous mode, the teleop trot (`roloma_sim.control.gait.TeleopGait`) from joystick commands in teleop.
- mode manager: `roloma_sim.control.modes.ModeManager` (teleop / autonomous, task start / completion /
  failure / abort).
- grasping: `roloma_sim.props.GraspManager` (equality constraints).

Thread safety: `submit_reference`, `submit_joy`, `set_command` only enqueue (any thread); every other
public method must be called from the thread that steps, or while holding `sim.lock` (the stepping
loop holds it for each control period). The ROS node (`roloma_planner.ros.nodes.simulator`) does exactly that.

    sim = Simulator(task="turn_wheel")
    sim.run(2.0)                     # stands in teleop
    print(sim.state().q, sim.prop_angles())
"""
from __future__ import annotations

import collections
import copy
import math
import threading
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import numpy as np

from roloma_planner.requests import JointReferenceSample

from roloma_sim import props as props_mod
from roloma_sim.control.controller import BLEND_TO_STAND, ControllerConfig, JointController, Reference, ReferenceRejected, \
    StandFeedforward, validate_sample
from roloma_sim.control.gait import Command, TeleopGait, joy_to_command
from roloma_sim.control.modes import AUTONOMOUS, TELEOP, ModeManager, Transition
from roloma_sim.scene import Scene


@dataclass
class SimState:
    """A snapshot of the simulated robot (Pinocchio convention) at sim time t [s]."""

    t: float
    q: np.ndarray            # (25,)
    v: np.ndarray            # (24,)
    tau: np.ndarray          # (18,) applied joint torques [N m]
    props: dict              # prop joint name -> angle [rad]
    mode: str
    controller: str          # controller status


@dataclass
class MocapPose:
    """Pose of a prop's target frame: world and relative to the robot base; quaternions (x, y, z, w)."""

    name: str
    position: np.ndarray
    quaternion: np.ndarray
    base_position: np.ndarray
    base_quaternion: np.ndarray


def _quat_xyzw(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return np.array([q[1], q[2], q[3], q[0]])


def _rotvec_to_R(w: np.ndarray) -> np.ndarray:
    th = float(np.linalg.norm(w))
    if th < 1e-12:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(th) * K + (1 - math.cos(th)) * K @ K


def tilt_of(q: np.ndarray) -> float:
    """[rad] angle between the base z axis and the world z axis (Pinocchio q)."""
    x, y, z, w = (float(c) for c in q[3:7])
    zz = 1 - 2 * (x * x + y * y) / (x * x + y * y + z * z + w * w)
    return float(math.acos(max(-1.0, min(1.0, zz))))


class Simulator:
    """MuJoCo robot + props + 400 Hz joint controller + mode manager + teleop gait.

    robot: RobotDescription (default load_robot()); task: the task whose prop stands in front of the
    robot (default layout, `roloma_sim.props.default_layout`), or placements: explicit prop placements
    (None with task None: no props); q0: initial configuration (25; default standing with the arm parked
    in teleop, standing with the arm up in autonomous); mode: initial mode (default config);
    physics_rate_hz: MuJoCo rate (default 1 / config/sim.yaml timestep); control_rate_hz: controller rate
    (default config/controller.yaml); mocap_noise: (position σ [m], rotation σ [rad]); visual: add the
    robot's visual meshes (only for rendering); preload: [m] the robot starts this much lower than q0,
    about the soft contacts' static penetration (else the first ~50 ms settle with a few mm of slip);
    sleep: let props at rest sleep (MuJoCo island sleeping; the robot never sleeps).
    """

    def __init__(self, robot=None, *, task: str | None = "turn_wheel",
                 placements: Sequence[props_mod.PropPlacement] | None = None, q0: np.ndarray | None = None,
                 mode: str | None = None, physics_rate_hz: float | None = None,
                 control_rate_hz: float | None = None, controller_config: dict | str | None = "controller",
                 sim_config: dict | str | None = "sim", mocap_noise: tuple[float, float] = (0.0, 0.0),
                 seed: int = 0, visual: bool = False, grasp_tolerance: float = props_mod.GRASP_TOLERANCE,
                 preload: float = 2e-4, sleep: bool = True):
        if robot is None:
            from roloma_planner.model.robot import load_robot

            robot = load_robot()
        self.robot = robot
        self.lock = threading.RLock()
        # ---- hardware: scene and props ---------------------------------------------------------------
        self.scene = Scene(robot, sim_config, visual=visual)
        if physics_rate_hz is not None:
            self.scene.spec.option.timestep = 1.0 / float(physics_rate_hz)
        if placements is None:
            placements = props_mod.default_layout(robot, task) if task is not None else []
        self.placements = list(placements)
        self.prop_infos = props_mod.build_props(self.scene, self.placements)
        pm = robot.model
        ee_joint = pm.frames[robot.frame_id(robot.ee_frame)].parentJoint
        from roloma_sim.model import body_name

        ee_body = body_name(pm, ee_joint)
        arm_bodies = [body_name(pm, pm.getJointId(j)) for j in robot.arm_joints[-2:]]
        props_mod.add_grasp_constraints(self.scene, self.prop_infos, arm_bodies, ee_body)
        # ---- controller -----------------------------------------------------------------------------------
        self.ctrl_config = ControllerConfig.from_yaml(robot, controller_config)
        if control_rate_hz is not None:
            self.ctrl_config.rate_hz = float(control_rate_hz)
        raw = self.ctrl_config.raw
        self.modes = ModeManager.from_config(raw.get("modes"))
        if mode is not None:
            self.modes = ModeManager(initial=mode, complete_after=self.modes.complete_after,
                                     auto_start_on_reference=self.modes.auto_start_on_reference)
        self.fall_tilt = math.radians(float((raw.get("modes") or {}).get("fall_tilt_deg", 45.0)))
        self.joy_cfg = dict(raw.get("joystick") or {})
        if q0 is None:
            q0 = robot.q_standing.copy()
            if self.modes.mode == TELEOP:
                q0[7:] = robot.q_arm_parked
        self.q0 = np.asarray(q0, dtype=float).copy()
        q_init = self.q0.copy()
        q_init[2] -= float(preload)     # start with the contacts' equilibrium penetration: no settling jolt
        self.model, self.data = self.scene.compile(q_init)
        if sleep:
            # props at rest sleep (MuJoCo 4 island sleeping): far cheaper steps; the robot (actuated)
            # never sleeps; contacts and active equalities with awake trees wake props up
            self.model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        self.rm = self.scene.robot_map
        self.dt = float(self.model.opt.timestep)
        self.ee_site = self.rm.sites[robot.ee_frame]
        self.foot_sites = [self.rm.sites[f] for f in robot.foot_frames]
        self.base_body = self.rm.bodies[1]
        self._prop_joint_adr: dict[str, int] = {}
        for info in self.prop_infos:
            for j in info.joints:
                jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)
                self._prop_joint_adr[j] = int(self.model.jnt_qposadr[jid])
            for j, val in info.initial_qpos.items():
                jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)
                # (not model.qpos0: MuJoCo measures hinge rotations from qpos0)
                self.data.qpos[self.model.jnt_qposadr[jid]] = val
        self._target_sites = {info.name: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, info.target_site)
                              for info in self.prop_infos}
        self._free_bodies = {b: mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, b)
                             for info in self.prop_infos for b in info.free_bodies}
        mujoco.mj_forward(self.model, self.data)
        self.grasps = props_mod.GraspManager(self.model, self.prop_infos, self.ee_site, grasp_tolerance)
        stand_legs = robot.q_standing[7:].copy()
        self.controller = JointController(self.ctrl_config, stand_legs, robot.arm_joint_indices,
                                          StandFeedforward(robot), parked_q=robot.q_arm_parked)
        self.controller.reset(self.q0[7:])
        self.gait = TeleopGait(robot, raw.get("gait"), self.ctrl_config.transition_speed)
        self.modes.listeners.append(self._on_mode_change)
        # ---- loop state --------------------------------------------------------------------------------
        self.rng = np.random.default_rng(seed)
        self.mocap_noise = (float(mocap_noise[0]), float(mocap_noise[1]))
        self._inbox: collections.deque = collections.deque(maxlen=4096)
        self._joy: collections.deque = collections.deque(maxlen=64)
        self._command = Command()
        self._command_t = -math.inf
        self._next_tick = 0.0
        self.ticks = 0
        self.tick_hooks: list[Callable[["Simulator"], None]] = []      # after each control tick
        self.pre_tick_hooks: list[Callable[["Simulator"], None]] = []  # before (reference sources)
        self.log: list[tuple[float, str]] = []                         # human-readable events
        self.log_sink: Callable[[str, str], None] | None = None        # (level, message), e.g. a ROS logger
        self.counters = {"references_submitted": 0, "references_accepted": 0, "references_rejected": 0,
                         "references_refused": 0, "joy_messages": 0}
        self._push: dict | None = None
        self.fell = False
        self._q, self._v = self.scene.get_state(self.data)
        self._foot_geom_ids = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, f"{f}_contact")
                               for f in robot.foot_frames]
        self._foot_of_geom = {g: k for k, g in enumerate(self._foot_geom_ids)}
        self._contact = np.zeros(len(self.foot_sites), dtype=bool)
        self._last_slip_t = 0.0
        self._vel6 = np.zeros(6)
        self._R9 = np.zeros(9)
        self._foot_r = float(robot.foot_radius)
        self.mark_feet()
        if self.modes.mode == TELEOP:
            self.gait.activate(0.0, self._q, self.controller.applied.q)

    # ---- logging ------------------------------------------------------------------------------------------
    def _log(self, msg: str, level: str = "info") -> None:
        self.log.append((self.t, msg))
        if len(self.log) > 2000:
            del self.log[:1000]
        if self.log_sink is not None:
            self.log_sink(level, msg)

    # ---- time / state (hardware side) ----------------------------------------------------------------
    @property
    def t(self) -> float:
        return float(self.data.time)

    @property
    def control_dt(self) -> float:
        return 1.0 / self.ctrl_config.rate_hz

    @property
    def mode(self) -> str:
        return self.modes.mode

    def robot_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(q (25), v (24)) in Pinocchio convention, now."""
        return self.scene.get_state(self.data)

    def state(self) -> SimState:
        q, v = self.robot_state()
        return SimState(self.t, q, v, self.controller.tau.copy(), self.prop_angles(), self.mode,
                        self.controller.status)

    def joint_state(self) -> tuple[list[str], np.ndarray, np.ndarray, np.ndarray]:
        """(names, positions, velocities, efforts) of the 18 joints (robot order)."""
        q, v = self.robot_state()
        return list(self.robot.joint_names), q[7:].copy(), v[6:].copy(), self.controller.tau.copy()

    def prop_angles(self) -> dict[str, float]:
        """Hinge angles [rad] of the props (e.g. wheel_hinge, lever_hinge, gate_hinge)."""
        return {j: float(self.data.qpos[a]) for j, a in self._prop_joint_adr.items()}

    def prop_positions(self) -> dict[str, np.ndarray]:
        """World positions [m] of free prop bodies (bucket, its handle, the object)."""
        return {b: self.data.xpos[i].copy() for b, i in self._free_bodies.items()}

    def foot_positions(self) -> np.ndarray:
        return np.array([self.data.site_xpos[s].copy() for s in self.foot_sites])

    def ee_position(self) -> np.ndarray:
        return self.data.site_xpos[self.ee_site].copy()

    def base_tilt(self) -> float:
        return tilt_of(self.robot_state()[0])

    def foot_displacement(self) -> float:
        """[m] largest horizontal displacement of a foot centre since `mark_feet()` (includes rolling)."""
        d = self.foot_positions() - self.q_feet_ref
        return float(np.max(np.linalg.norm(d[:, :2], axis=1)))

    def foot_slip(self) -> float:
        """[m] largest sliding distance of a foot on the ground since `mark_feet()` (or the start): the
        tangential velocity of the sphere's *contact point* (centre velocity + ω × (−r n)) integrated
        while the foot touches the ground. A foot sphere rolling without sliding (legs stretching while
        the shank turns) does not count: its centre moves by r Δθ but it does not slip."""
        return float(np.max(np.linalg.norm(self._slip, axis=1)))

    def feet_in_contact(self) -> np.ndarray:
        return self._contact.copy()

    def mark_feet(self) -> None:
        self.q_feet_ref = self.foot_positions()
        self._slip = np.zeros((len(self.foot_sites), 3))

    def _update_slip(self, dt: float) -> None:
        d = self.data
        nf = len(self.foot_sites)
        contact = np.zeros(nf, dtype=bool)
        normals = [None] * nf
        if d.ncon:
            geoms = d.contact.geom          # (ncon, 2)
            frames = d.contact.frame        # (ncon, 9): normal first
            lut = self._foot_of_geom
            for c in range(d.ncon):         # the first contact of each foot gives its ground normal
                for gid in geoms[c]:
                    k = lut.get(int(gid))
                    if k is not None and not contact[k]:
                        contact[k] = True
                        n = frames[c, :3]
                        normals[k] = n if n[2] >= 0 else -n          # ground normal, pointing up
        self._contact = contact
        if dt <= 0 or not contact.any():
            return
        vel = self._vel6
        r = self._foot_r
        for i in range(nf):
            if not contact[i]:
                continue
            mujoco.mj_objectVelocity(self.model, d, mujoco.mjtObj.mjOBJ_SITE, self.foot_sites[i], vel, 0)
            wx, wy, wz, vx, vy, vz = vel
            nx, ny, nz = normals[i]
            # contact point velocity v + w x (-r n), then its tangential part
            cx = vx - r * (wy * nz - wz * ny)
            cy = vy - r * (wz * nx - wx * nz)
            cz = vz - r * (wx * ny - wy * nx)
            dn = cx * nx + cy * ny + cz * nz
            sl = self._slip[i]
            sl[0] += (cx - dn * nx) * dt
            sl[1] += (cy - dn * ny) * dt
            sl[2] += (cz - dn * nz) * dt

    def _read_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Fast robot state (Pinocchio convention) for the control tick."""
        rm = self.rm
        qpos = self.data.qpos[rm.qpos_slice]
        qvel = self.data.qvel[rm.qvel_slice]
        q = qpos.copy()
        w, x, y, z = qpos[3:7]
        nrm = math.sqrt(w * w + x * x + y * y + z * z)
        q[3:7] = (x / nrm, y / nrm, z / nrm, w / nrm)
        R = self._R9
        mujoco.mju_quat2Mat(R, qpos[3:7] / nrm)
        v = qvel.copy()
        v[:3] = R.reshape(3, 3).T @ qvel[:3]
        return q, v

    def mocap(self, noise: bool = True) -> dict[str, MocapPose]:
        """Target-frame poses of every prop, world and base-relative (optional Gaussian noise)."""
        q, _ = self.robot_state()
        from roloma_sim.pin_mujoco import base_rotation

        Rb, pb = base_rotation(q), q[:3]
        out = {}
        sp, sr = self.mocap_noise if noise else (0.0, 0.0)
        for name, sid in self._target_sites.items():
            p = self.data.site_xpos[sid].copy()
            R = self.data.site_xmat[sid].reshape(3, 3).copy()
            if sp > 0:
                p = p + self.rng.normal(scale=sp, size=3)
            if sr > 0:
                R = _rotvec_to_R(self.rng.normal(scale=sr, size=3)) @ R
            pr = Rb.T @ (p - pb)
            Rr = Rb.T @ R
            out[name] = MocapPose(name, p, _quat_xyzw(R), pr, _quat_xyzw(Rr))
        return out

    # ---- inputs (any thread) --------------------------------------------------------------------------
    def submit_reference(self, sample: JointReferenceSample) -> tuple[bool, str]:
        """Offer a reference sample; validated now (thread-safe), used at the next control tick.

        Returns (accepted, reason). A rejected sample is counted and logged; the robot keeps its
        current reference."""
        self.counters["references_submitted"] += 1
        try:
            ref = validate_sample(sample, self.ctrl_config, self.t)
        except ReferenceRejected as e:
            self.counters["references_rejected"] += 1
            with self.lock:
                self.controller.reject(str(e), self.t)
            self._log(f"reference rejected (sample {sample.index} of '{sample.trajectory_id}'): {e}", "warn")
            return False, str(e)
        self._inbox.append(ref)
        return True, ""

    def submit_joy(self, axes: Sequence[float], buttons: Sequence[int] = ()) -> None:
        """A sensor_msgs/Joy-like input (axes, buttons), mapped with config/controller.yaml."""
        self.counters["joy_messages"] += 1
        self._joy.append((list(axes), list(buttons)))

    def set_command(self, vx: float = 0.0, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        """Direct teleop command (as from the joystick, same mode rules)."""
        self._joy.append(Command(float(vx), float(vy), float(yaw_rate)))

    # ---- mode / task / grasp (stepping thread or with the lock) ------------------------------------
    def request_mode(self, mode: str, reason: str = "requested") -> tuple[bool, str]:
        with self.lock:
            return self.modes.request(mode, self.t, reason)

    def start_task(self, task_id: str = "task", count: int = 0) -> tuple[bool, str]:
        with self.lock:
            return self.modes.start_task(task_id, self.t, count)

    def abort(self, reason: str = "abort requested") -> tuple[bool, str]:
        with self.lock:
            return self.modes.abort(self.t, reason)

    def grasp(self, prop: str | None = None, name: str | None = None,
              tolerance: float | None = None) -> tuple[bool, str]:
        with self.lock:
            ok, msg = self.grasps.grasp(self.data, name=name, prop=prop, tolerance=tolerance)
            self._log(("" if ok else "grasp refused: ") + msg, "info" if ok else "warn")
            return ok, msg

    def release(self) -> tuple[bool, str]:
        with self.lock:
            ok, msg = self.grasps.release(self.data)
            if ok:
                self._log(msg)
            return ok, msg

    def _on_mode_change(self, tr: Transition) -> None:
        self._log(f"mode {tr.old} -> {tr.new}: {tr.reason}")
        if tr.new == TELEOP:
            if self.grasps.active is not None:
                ok, msg = self.grasps.release(self.data)
                self._log(msg)
            q, _ = self.robot_state()
            self.gait.activate(self.t, q, self.controller.applied.q)
        else:
            self.gait.deactivate()
            # hold where the gait left the robot until samples arrive
            self.controller.reset(self.controller.applied.q, self.controller.applied.tau_ff, self.t)

    # ---- pushes ---------------------------------------------------------------------------------------
    def set_push(self, body: str | int | None, force: np.ndarray | None, point: np.ndarray | None = None) -> None:
        """Apply a world force [N] at a point of `body` (a body name/id or a site name; default point: the
        site or the body origin) through xfrc_applied with the moment (p - xipos) x F. None clears it."""
        self.data.xfrc_applied[:] = 0.0
        if body is None or force is None:
            self._push = None
            return
        m = self.model
        site = -1
        if isinstance(body, str):
            site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, body)
            bid = int(m.site_bodyid[site]) if site >= 0 else mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, body)
        else:
            bid = int(body)
        if bid < 0:
            raise ValueError(f"no body or site named '{body}'")
        if point is not None:
            R = self.data.xmat[bid].reshape(3, 3)
            local = R.T @ (np.asarray(point, dtype=float) - self.data.xpos[bid])
        elif site >= 0:
            local = m.site_pos[site].copy()
        else:
            local = np.zeros(3)
        self._push = {"body": bid, "local": local, "force": np.asarray(force, dtype=float).copy()}
        self._apply_push()

    def _apply_push(self) -> None:
        p = self._push
        if p is None:
            return
        b = p["body"]
        R = self.data.xmat[b].reshape(3, 3)
        pt = self.data.xpos[b] + R @ p["local"]
        F = p["force"]
        self.data.xfrc_applied[b, :3] = F
        self.data.xfrc_applied[b, 3:] = np.cross(pt - self.data.xipos[b], F)

    # ---- the loop -----------------------------------------------------------------------------------------
    def _control_tick(self) -> None:
        t = self.t
        for hook in self.pre_tick_hooks:
            hook(self)
        q, v = self._read_state()
        self._q, self._v = q, v
        self._update_slip(t - self._last_slip_t)
        self._last_slip_t = t
        # joystick
        while self._joy:
            item = self._joy.popleft()
            if isinstance(item, Command):
                cmd, buttons = item, []
            else:
                axes, buttons = item
                cmd = joy_to_command(axes, self.joy_cfg)
            self._handle_buttons(buttons)
            if self.modes.accept_joystick():
                self._command, self._command_t = cmd, t
        # external references
        while self._inbox:
            ref: Reference = self._inbox.popleft()
            ok, why = self.modes.accept_reference(ref.index, ref.count, ref.trajectory_id, t)
            if ok and self.mode == AUTONOMOUS:
                if self.controller.set_reference(ref, t):
                    self.counters["references_accepted"] += 1
                else:
                    self.counters["references_rejected"] += 1
                    self._log(f"reference rejected (sample {ref.index} of '{ref.trajectory_id}'): "
                              f"{self.controller.last_rejection}", "warn")
            else:
                self.counters["references_refused"] += 1
                if self.counters["references_refused"] in (1, 10, 100) or self.counters["references_refused"] % 1000 == 0:
                    self._log(f"reference refused ({self.counters['references_refused']} so far): {why}", "warn")
        # teleop gait
        if self.mode == TELEOP and self.gait.active:
            timeout = float(self.joy_cfg.get("timeout", 0.5))
            cmd = self._command if t - self._command_t <= timeout else Command()
            self.controller.set_direct(self.gait.update(t, q, v, cmd), t)
        tau = self.controller.update(t, q[7:], v[6:])
        self.data.ctrl[self.rm.actuators] = tau
        for ev in self.controller.drain_events():
            if ev.kind == "rejected":
                continue            # already logged by submit_reference
            if ev.kind == "status" and self.mode == TELEOP:
                continue            # the gait's stream: not interesting
            self._log(f"controller: {ev.message}", "warn" if "no sample" in ev.message else "info")
        # progress, completion, failure
        last = self.controller.last_sample
        if self.mode == AUTONOMOUS and last is not None and self.controller.status == "tracking":
            self.modes.on_applied(last.index, last.count, last.trajectory_id, t)
        tilt = tilt_of(q)
        fallen = tilt > self.fall_tilt or q[2] < 0.08
        if fallen and not self.fell:
            self.fell = True
            self._log(f"robot fell (tilt {math.degrees(tilt):.1f} deg, base z {q[2]:.3f} m)", "error")
        self.modes.update(t, fallen=fallen, stream_dead=self.controller.status == BLEND_TO_STAND)
        self.ticks += 1
        for hook in self.tick_hooks:
            hook(self)

    def _handle_buttons(self, buttons: Sequence[int]) -> None:
        b = self.joy_cfg.get("buttons") or {}
        for mode in (TELEOP, AUTONOMOUS):
            idx = b.get(mode)
            if idx is not None and 0 <= int(idx) < len(buttons) and buttons[int(idx)]:
                if self.mode != mode:
                    self.modes.request(mode, self.t, "joystick button")

    def step(self, n: int = 1) -> None:
        """Advance `n` physics steps, running the controller whenever a tick is due."""
        for _ in range(n):
            if self.data.time >= self._next_tick - 1e-9:
                self._control_tick()
                self._next_tick += self.control_dt
                if self._next_tick < self.data.time:      # (after a restore / time jump)
                    self._next_tick = self.data.time + self.control_dt
            self._apply_push()
            mujoco.mj_step(self.model, self.data)

    def run(self, duration: float, realtime: bool = False, rtf: float = 1.0,
            until: Callable[["Simulator"], bool] | None = None) -> float:
        """Simulate `duration` s (at `rtf` x real time if realtime, else as fast as possible), holding
        `self.lock` per control period. Stops early if `until(sim)` is true. Returns the wall time."""
        t_end = self.t + duration
        wall0, sim0 = time.perf_counter(), self.t
        steps_per_chunk = max(1, int(round(self.control_dt / self.dt)))
        while self.t < t_end - 1e-9:
            with self.lock:
                n = min(steps_per_chunk, max(1, int(round((t_end - self.t) / self.dt))))
                self.step(n)
            if until is not None and until(self):
                break
            if realtime:
                ahead = (self.t - sim0) / rtf - (time.perf_counter() - wall0)
                if ahead > 0:
                    time.sleep(ahead)
        return time.perf_counter() - wall0

    # ---- snapshots ---------------------------------------------------------------------------------------
    def snapshot(self) -> dict:
        """Everything needed to rewind: physics data, equality data, controller, gait, modes, grasp."""
        d = mujoco.MjData(self.model)
        mujoco.mj_copyData(d, self.model, self.data)
        return {"data": d, "eq_data": self.model.eq_data.copy(),
                "py": copy.deepcopy({"controller": self.controller, "gait_state": self._gait_state(),
                                     "modes": (self.modes.mode, self.modes.task, dict(self.modes.counters)),
                                     "grasp": self.grasps.active, "next_tick": self._next_tick,
                                     "ticks": self.ticks, "command": (self._command, self._command_t),
                                     "feet": self.q_feet_ref, "fell": self.fell, "slip": self._slip,
                                     "slip_t": self._last_slip_t})}

    def _gait_state(self) -> dict:
        return {k: v for k, v in self.gait.__dict__.items() if k not in ("robot", "model", "data")}

    def restore(self, snap: dict) -> None:
        mujoco.mj_copyData(self.data, self.model, snap["data"])
        self.model.eq_data[:] = snap["eq_data"]
        py = copy.deepcopy(snap["py"])
        self.controller = py["controller"]
        self.gait.__dict__.update(py["gait_state"])
        self.modes.mode, self.modes.task, counters = py["modes"]
        self.modes.counters.update(counters)
        self.grasps.active = py["grasp"]
        self._next_tick, self.ticks = py["next_tick"], py["ticks"]
        self._command, self._command_t = py["command"]
        self.q_feet_ref, self.fell = py["feet"], py["fell"]
        self._slip, self._last_slip_t = py["slip"], py["slip_t"]
        self._inbox.clear()
        self._joy.clear()
        self.set_push(None, None)
        mujoco.mj_forward(self.model, self.data)


# ---- trajectories as a 400 Hz sample stream (in process) ----------------------------------------------------
class TrajectoryStreamer:
    """Feeds a planned trajectory to a Simulator as timed reference samples, exactly as the ROS streamer
    does (`roloma_planner.execution.ReferenceSchedule`: each sample stamped with the sim time at which it
    applies, sent `lookahead` s ahead of the sim clock; same validation, buffer and controller path).

    Attach with `sim.pre_tick_hooks.append(streamer)`; sample 0 applies at sim time `t_start` (default:
    one control period from now); stops after the last sample (or at `stop_at` [s] of trajectory time, to test a dying stream).
    """

    def __init__(self, traj, sim: Simulator, t_start: float | None = None, trajectory_id: str = "",
                 stop_at: float | None = None, rate_hz: float | None = None, lookahead: float = 0.1):
        from roloma_planner.execution import ReferenceSchedule

        self.schedule = ReferenceSchedule(traj, float(rate_hz or sim.ctrl_config.rate_hz),
                                          trajectory_id or str(traj.meta.get("task", "trajectory")),
                                          joint_names=list(sim.robot.joint_names))
        self.schedule.start(sim.t + sim.control_dt if t_start is None else float(t_start))
        self.ref = self.schedule.ref
        self.count = self.schedule.count
        self.t_start = self.schedule.t_start
        self.trajectory_id = self.schedule.trajectory_id
        self.stop_at = stop_at
        self.lookahead = float(lookahead)
        self.sent = 0
        self.results: list[tuple[bool, str]] = []

    @property
    def last(self) -> int:
        """Index of the last sample sent (-1: none)."""
        return self.schedule.next - 1

    @last.setter
    def last(self, k: int) -> None:
        self.schedule.next = k + 1

    @property
    def done(self) -> bool:
        return self.schedule.done

    def __call__(self, sim: Simulator) -> None:
        for k in self.schedule.due(sim.t, self.lookahead, self.stop_at):
            self.sent += 1
            ok, why = sim.submit_reference(self.schedule.sample(k))
            if not ok:
                self.results.append((ok, why))


# ---- executing a planned trajectory (roloma sim-run, tests) ---------------------------------------------------
def task_prop_for(robot, traj) -> props_mod.PropPlacement | None:
    """The prop a trajectory's task manipulates, placed at the trajectory's target (meta)."""
    task = traj.meta.get("task")
    tp = traj.meta.get("task_params") or {}
    if task not in props_mod.TASK_PROPS:
        return None
    return props_mod.task_placement(robot, task, params=tp, target_position=tp.get("target_position"),
                                    target_rotation=tp.get("target_rotation"))


def execute_trajectory(traj, sim: Simulator | None = None, *, robot=None, props: bool = True,
                       grasp: bool = True, settle: float = 0.25, after: float = 0.0, realtime: bool = False,
                       rtf: float = 1.0, video: str | None = None, video_fps: float = 30.0, video_size=(640, 480),
                       stop_at: float | None = None, hooks: Sequence[Callable[[Simulator], None]] = (),
                       lookahead: float = 0.1) -> dict:
    """Run `traj` (a `roloma_planner.trajectory.Trajectory`) in the simulator through the timed 400 Hz
    reference stream and the joint controller, the same path as the running system: samples stamped in
    sim time (`ReferenceSchedule`), the grasp and release of the task's prop at their sim times
    (`GraspSteps`, from meta["execution"]), the outcome measured by the `TaskMonitor` and judged against
    the plan (`judge`). Returns metrics (JSON-able):

    outcome (the judged task outcome: done, why_not, prop motion achieved vs planned, grasp, fell,
    tracking error), fell, ee_tracking_error_max_m / _rms_m (measured EE vs the planned EE of the same
    sample, world), prop_angle_change_rad and prop_angle_planned_rad, foot_slip_max_m (sliding at the
    contact points), foot_displacement_max_m (foot centres, includes rolling), base_tilt_max_deg, grasp,
    mode history...

    sim: an existing Simulator (its robot must stand at traj.q[0]); default: a new one in autonomous
    mode with the task's prop at the trajectory's target. after: seconds simulated after the trajectory
    plus `settle` (e.g. to see the switch back to teleop). stop_at: stop the stream at that trajectory
    time. realtime/rtf: pace the simulation at rtf x real time (the result does not depend on it).
    """
    import pinocchio as pin

    from roloma_planner.execution import GraspSteps, judge

    from roloma_sim.outcome import TaskMonitor

    if sim is None:
        if robot is None:
            from roloma_planner.model.robot import load_robot

            robot = load_robot()
        pl = task_prop_for(robot, traj) if props else None
        sim = Simulator(robot, placements=[pl] if pl is not None else [], q0=traj.q[0], mode=AUTONOMOUS,
                        visual=video is not None)
    robot = sim.robot
    streamer = TrajectoryStreamer(traj, sim, t_start=sim.t + sim.control_dt, stop_at=stop_at, lookahead=lookahead)
    spec = streamer.schedule.spec
    if not grasp:
        spec.grasp = False
    prop_name = spec.prop if spec.prop and any(i.name == spec.prop for i in sim.prop_infos) else None
    if prop_name is None:                  # no such prop in this scene: nothing to grasp or to judge it by
        spec = type(spec)()
    sim.start_task(streamer.trajectory_id, streamer.count)
    steps = GraspSteps(spec, streamer.t_start, streamer.schedule.t_end)
    monitor = TaskMonitor(sim)
    ref = streamer.ref
    pdata = robot.model.createData()
    fid = robot.frame_id(robot.ee_frame)
    ee_plan = np.empty((streamer.count, 3))
    for k in range(streamer.count):
        pin.framesForwardKinematics(robot.model, pdata, ref["q"][k])
        ee_plan[k] = pdata.oMf[fid].translation
    joint = spec.prop_joint if prop_name else None
    angle0 = sim.prop_angles().get(joint, 0.0) if joint else 0.0
    rec = {"t": [], "ee_err": [], "tilt": [], "angle": [], "q": []}
    grasp_state = {"ok": False, "message": "no prop to grasp"}
    sim.mark_feet()
    t_end = streamer.t_start + traj.duration + settle

    def post(s: Simulator) -> None:
        action = steps.poll(s.t)
        if action == "grasp":
            ok, msg = s.grasp(prop=prop_name)
            steps.grasp_result(ok)
            grasp_state.update(ok=ok, message=msg, t=s.t - streamer.t_start, attempts=steps.attempts)
        elif action == "release":
            s.release()
        k = streamer.schedule.index_at(s.t)
        if k < 0:
            return
        if s.t <= t_end + 1e-9:
            rec["t"].append(s.t - streamer.t_start)
            rec["ee_err"].append(float(np.linalg.norm(s.ee_position() - ee_plan[k])))
            rec["tilt"].append(tilt_of(s._q))
            rec["angle"].append(s.prop_angles().get(joint, 0.0) if joint else 0.0)

    frames: list[np.ndarray] = []
    renderer = None
    if video is not None:
        from roloma_sim.render import SceneRenderer

        renderer = SceneRenderer(sim.scene, video_size[0], video_size[1])
        next_frame = [sim.t]

        def grab(s: Simulator) -> None:
            if s.t >= next_frame[0] - 1e-9:
                next_frame[0] += 1.0 / video_fps
                frames.append(renderer.render_data(s.data))

    added_pre, added = [streamer], [post, monitor] + ([grab] if renderer is not None else []) + list(hooks)
    sim.pre_tick_hooks.extend(added_pre)
    sim.tick_hooks.extend(added)
    wall = 0.0
    slip_task = disp_task = 0.0
    try:
        wall += sim.run(t_end - sim.t, realtime=realtime, rtf=rtf)
        slip_task, disp_task = sim.foot_slip(), sim.foot_displacement()
        if after > 0 or monitor.current is not None:
            # the task ends (completed, failed) in sim time after its last sample; wait for it, bounded
            wall += sim.run(max(after, 0.0), realtime=realtime, rtf=rtf)
            extra = 0.0
            while monitor.current is not None and extra < 2.0:
                wall += sim.run(sim.control_dt, realtime=realtime, rtf=rtf)
                extra += sim.control_dt
    finally:
        for h in added_pre:
            sim.pre_tick_hooks.remove(h)
        for h in added:
            sim.tick_hooks.remove(h)
        if renderer is not None:
            renderer.close()
    if video is not None and frames:
        from roloma_sim.render import write_mp4

        write_mp4(frames, video, fps=video_fps)
    measured = monitor.results[-1] if monitor.results else {
        "trajectory_id": streamer.trajectory_id, "outcome": "running", "reason": "the task did not end",
        "prop_motion_rad": {}, "grasped": sim.grasps.active_prop or "", "fell": bool(sim.fell)}
    outcome = judge(spec, measured)
    ee = np.asarray(rec["ee_err"]) if rec["ee_err"] else np.zeros(1)
    q_end, _ = sim.robot_state()
    return {
        "task": traj.meta.get("task"), "duration_s": traj.duration, "fell": bool(sim.fell),
        "outcome": outcome, "done": outcome["done"],
        "ee_tracking_error_max_m": float(ee.max()), "ee_tracking_error_rms_m": float(np.sqrt(np.mean(ee ** 2))),
        "ee_tracking_error_final_m": float(ee[-1]),
        "prop": prop_name, "prop_angle_change_rad": float(rec["angle"][-1] - angle0) if rec["angle"] else 0.0,
        "prop_angle_change_deg": math.degrees(rec["angle"][-1] - angle0) if rec["angle"] else 0.0,
        "prop_angle_planned_rad": spec.expected_prop_motion_rad,
        "foot_slip_max_m": float(slip_task), "foot_displacement_max_m": float(disp_task),
        "base_tilt_max_deg": math.degrees(max(rec["tilt"])) if rec["tilt"] else 0.0,
        "base_position_final": q_end[:3].tolist(),
        "grasp": grasp_state,
        "mode_final": sim.mode, "modes": [(round(tr.t, 4), tr.old, tr.new, tr.reason) for tr in sim.modes.history],
        "controller": sim.controller.summary(), "references_rejected": sim.counters["references_rejected"],
        "samples_sent": streamer.sent, "sim_time_s": sim.t, "wall_time_s": wall,
        "real_time_factor": (sim.t - streamer.t_start) / wall if wall > 0 else None,
        "video": video if video is not None and frames else None, "video_frames": len(frames),
    }
