"""The simulated robot: MuJoCo hardware that runs the robot's control loop (no ROS).

Pieces (like ros2_control: a hardware interface and the controllers it runs):
- hardware: MuJoCo (`Scene` + props) stepped at `physics_rate_hz` (1 kHz default); state out in
  Pinocchio convention (q 25, v 24), prop joint angles, motion-capture poses; torques in (`data.ctrl`).
- control loop: `roloma_sim.control.loop.ControlLoop` (would run unchanged on the robot), ticked with the
  measured state; its torques are written to the actuators. It holds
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

import copy
import math
import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Callable, Sequence

import mujoco
import numpy as np
import pinocchio as pin

from roloma_sim import props as props_mod
from roloma_sim.control.controller import ControllerConfig
from roloma_sim.control.loop import ControlLoop, tilt_of
from roloma_sim.control.modes import TELEOP, Transition
from roloma_sim.control.reference import JointReferenceSample
from roloma_sim.control.settings import load_controller_settings
from roloma_sim.model import body_name
from roloma_sim.pin_mujoco import base_rotation, quat_xyzw_from_matrix
from roloma_sim.scene import Scene, terrain_of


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


def _from_loop(name: str, doc: str) -> property:
    """A read-only attribute of the simulator that is its control loop's `name`."""
    return property(lambda self: getattr(self.loop, name), doc=doc)


class Simulator:
    """The simulated robot: MuJoCo hardware (robot, props, grasps, pushes, motion capture) running the
    robot's `ControlLoop` (controller + mode switcher + teleop gait) every control period.

    robot: RobotDescription (default load_robot()); task: the task whose prop stands in front of the
    robot (default layout, `roloma_sim.props.default_layout`), or placements: explicit prop placements
    (None with task None: no props); q0: initial configuration (25; default standing with the arm parked
    in teleop, standing with the arm up in autonomous); start_pose: (x [m], y [m], yaw [rad]) to stand at on the
    scene's terrain instead (a ramp: the base tilted with it, each foot on the surface under it); layout: "task"
    (the default layout around the task's prop) or "facility" (config/facility.yaml: every prop at its station;
    explicit placements win); mode: initial mode (default config);
    physics_rate_hz: MuJoCo rate (default 1 / config/sim.yaml timestep); control_rate_hz: controller rate
    (default config/controller.yaml rate_hz); mocap_noise: (position σ [m], rotation σ [rad]); visual: add
    the robot's visual meshes (only for rendering); preload: [m] the robot starts this much lower than q0,
    about the soft contacts' static penetration (else the first ~50 ms settle with a few mm of slip);
    sleep: let props at rest sleep (MuJoCo island sleeping; the robot never sleeps).
    """

    def __init__(self, robot=None, *, task: str | None = "turn_wheel",
                 placements: Sequence[props_mod.PropPlacement] | None = None, q0: np.ndarray | None = None,
                 mode: str | None = None, physics_rate_hz: float | None = None,
                 control_rate_hz: float | None = None, controller_config: dict | str = "controller",
                 sim_config: dict | str = "sim", mocap_noise: tuple[float, float] = (0.0, 0.0),
                 seed: int = 0, visual: bool = False, grasp_tolerance: float = props_mod.GRASP_TOLERANCE,
                 preload: float = 2e-4, sleep: bool = True, start_pose: Sequence[float] | None = None,
                 layout: str = "task"):
        if robot is None:
            from roloma_planner.model.robot import load_robot

            robot = load_robot()
        self.robot = robot
        self.lock = threading.RLock()
        self.log: list[tuple[float, str]] = []                         # human-readable events
        self.log_sink: Callable[[str, str], None] | None = None        # (level, message), e.g. a ROS logger
        self.ctrl_config = _controller_config(robot, controller_config, control_rate_hz)
        initial_mode = mode or self.ctrl_config.settings.modes.initial
        if q0 is None:
            q0 = robot.q_standing.copy()
            if initial_mode == TELEOP:
                q0[7:] = robot.q_arm_parked
        self.q0 = np.asarray(q0, dtype=float).copy()
        if layout not in ("task", "facility"):
            raise ValueError(f"layout must be 'task' or 'facility', not {layout!r}")
        if placements is None and layout == "facility":
            placements = props_mod.facility_layout(robot)
        self._build_hardware(task, placements, sim_config, physics_rate_hz, visual, preload, sleep, grasp_tolerance)
        if start_pose is not None:
            self._stand_at(start_pose, preload)
        self.loop = ControlLoop(robot, self.ctrl_config, self.q0, mode=mode, read_state=self.robot_state,
                                log=self._log, terrain=self.terrain)
        self.loop.transition_hooks.append(self._release_grasp_for_teleop)
        self.rng = np.random.default_rng(seed)
        self.mocap_noise = (float(mocap_noise[0]), float(mocap_noise[1]))
        self._next_tick = 0.0
        self.tick_hooks: list[Callable[["Simulator"], None]] = []      # after each control tick
        self.pre_tick_hooks: list[Callable[["Simulator"], None]] = []  # before (reference sources)
        self._push: dict | None = None
        self._contact = np.zeros(len(self.foot_sites), dtype=bool)
        self._last_slip_t = 0.0
        self._vel6 = np.zeros(6)
        self._R9 = np.zeros(9)
        self._foot_r = float(robot.foot_radius)
        self.mark_feet()

    def _build_hardware(self, task, placements, sim_config, physics_rate_hz, visual, preload, sleep,
                        grasp_tolerance) -> None:
        """The MuJoCo model and data: robot, floor, props and grasp constraints; index its sites/joints."""
        robot = self.robot
        self.scene = Scene(robot, sim_config, visual=visual)
        if physics_rate_hz is not None:
            self.scene.spec.option.timestep = 1.0 / float(physics_rate_hz)
        if placements is None:
            placements = props_mod.default_layout(robot, task) if task is not None else []
        self.placements = list(placements)
        self.prop_infos = props_mod.build_props(self.scene, self.placements)
        pm = robot.model
        ee_body = body_name(pm, pm.frames[robot.frame_id(robot.ee_frame)].parentJoint)
        arm_bodies = [body_name(pm, pm.getJointId(j)) for j in robot.arm_joints[-2:]]
        props_mod.add_grasp_constraints(self.scene, self.prop_infos, arm_bodies, ee_body)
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
        self._index_props()
        self._foot_geom_ids = [self._id(mujoco.mjtObj.mjOBJ_GEOM, f"{f}_contact") for f in robot.foot_frames]
        self._foot_of_geom = {g: k for k, g in enumerate(self._foot_geom_ids)}
        mujoco.mj_forward(self.model, self.data)
        self.terrain = terrain_of(self.model, self.data, self.scene.surface_offset)   # what the planner stands on
        self.grasps = props_mod.GraspManager(self.model, self.prop_infos, self.ee_site, grasp_tolerance)

    def _stand_at(self, pose: Sequence[float], preload: float) -> None:
        """Start standing at pose (x [m], y [m], yaw [rad]) on the scene's terrain (`RobotDescription.standing_on`):
        legs from there, the arm as q0 chose for the mode."""
        q = self.robot.standing_on(self.terrain, float(pose[0]), float(pose[1]), float(pose[2]))
        arm = np.asarray(self.robot.arm_joint_indices) + 7
        q[arm] = self.q0[arm]
        self.q0 = q
        q_init = q.copy()
        q_init[2] -= float(preload)
        self.scene.set_state(self.data, q_init)

    def _id(self, kind, name: str) -> int:
        return mujoco.mj_name2id(self.model, kind, name)

    def _index_props(self) -> None:
        """qpos addresses of the prop joints (set to their initial angles), target sites, free bodies."""
        self.prop_joint_qpos_adr = props_mod.joint_qpos_addresses(self.model, self.prop_infos)
        for info in self.prop_infos:
            for j, val in info.initial_qpos.items():
                # (not model.qpos0: MuJoCo measures hinge rotations from qpos0)
                self.data.qpos[self.model.jnt_qposadr[self._id(mujoco.mjtObj.mjOBJ_JOINT, j)]] = val
        self._target_sites = {info.name: self._id(mujoco.mjtObj.mjOBJ_SITE, info.target_site)
                              for info in self.prop_infos}
        self._free_bodies = {b: self._id(mujoco.mjtObj.mjOBJ_BODY, b)
                             for info in self.prop_infos for b in info.free_bodies}

    # ---- the control loop's state (the robot side), read through the loop ------------------------------
    controller = _from_loop("controller", "the JointController")
    modes = _from_loop("modes", "the ModeManager")
    gait = _from_loop("gait", "the TeleopGait")
    counters = _from_loop("counters", "reference and joystick counters")
    fell = _from_loop("fell", "True once the robot has fallen")
    ticks = _from_loop("ticks", "control ticks so far")
    q_measured = _from_loop("q", "(25) the configuration the controller read at its last tick (Pinocchio convention)")
    v_measured = _from_loop("v", "(24) the velocity the controller read at its last tick (Pinocchio convention)")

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

    def prop_angles(self) -> dict[str, float]:
        """Hinge angles [rad] of the props (e.g. wheel_hinge, lever_hinge, gate_hinge)."""
        return {j: float(self.data.qpos[a]) for j, a in self.prop_joint_qpos_adr.items()}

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
        Rb, pb = base_rotation(q), q[:3]
        out = {}
        sp, sr = self.mocap_noise if noise else (0.0, 0.0)
        for name, sid in self._target_sites.items():
            p = self.data.site_xpos[sid].copy()
            R = self.data.site_xmat[sid].reshape(3, 3).copy()
            if sp > 0:
                p = p + self.rng.normal(scale=sp, size=3)
            if sr > 0:
                R = pin.exp3(self.rng.normal(scale=sr, size=3)) @ R
            pr = Rb.T @ (p - pb)
            Rr = Rb.T @ R
            out[name] = MocapPose(name, p, quat_xyzw_from_matrix(R), pr, quat_xyzw_from_matrix(Rr))
        return out

    # ---- inputs (any thread) --------------------------------------------------------------------------
    def submit_reference(self, sample: JointReferenceSample) -> tuple[bool, str]:
        """Offer a reference sample; validated now (thread-safe), used at the next control tick.

        Returns (accepted, reason). A rejected sample is counted and logged; the robot keeps its
        current reference."""
        return self.loop.submit_reference(sample, self.t, self.lock)

    def submit_joy(self, axes: Sequence[float], buttons: Sequence[int] = ()) -> None:
        """A sensor_msgs/Joy-like input (axes, buttons), mapped with config/controller.yaml."""
        self.loop.submit_joy(axes, buttons)

    def set_command(self, vx: float = 0.0, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        """Direct teleop command (as from the joystick, same mode rules)."""
        self.loop.set_command(vx, vy, yaw_rate)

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

    def _release_grasp_for_teleop(self, tr: Transition) -> None:
        if tr.new == TELEOP and self.grasps.active is not None:
            ok, msg = self.grasps.release(self.data)
            self._log(msg)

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
        """Read the state, run the control loop, write its torques (the hardware's side of a tick)."""
        t = self.t
        for hook in self.pre_tick_hooks:
            hook(self)
        q, v = self._read_state()
        self._update_slip(t - self._last_slip_t)
        self._last_slip_t = t
        self.data.ctrl[self.rm.actuators] = self.loop.tick(t, q, v)
        for hook in self.tick_hooks:
            hook(self)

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
        """Everything needed to rewind: physics data, equality data, control loop, grasp, metrics."""
        d = mujoco.MjData(self.model)
        mujoco.mj_copyData(d, self.model, self.data)
        return {"data": d, "eq_data": self.model.eq_data.copy(),
                "py": copy.deepcopy({"loop": self.loop.snapshot_state(), "grasp": self.grasps.active,
                                     "next_tick": self._next_tick, "feet": self.q_feet_ref, "slip": self._slip,
                                     "slip_t": self._last_slip_t})}

    def restore(self, snap: dict) -> None:
        mujoco.mj_copyData(self.data, self.model, snap["data"])
        self.model.eq_data[:] = snap["eq_data"]
        py = copy.deepcopy(snap["py"])
        self.loop.restore_state(py["loop"])
        self.grasps.active = py["grasp"]
        self._next_tick = py["next_tick"]
        self.q_feet_ref = py["feet"]
        self._slip, self._last_slip_t = py["slip"], py["slip_t"]
        self.set_push(None, None)
        mujoco.mj_forward(self.model, self.data)


def _controller_config(robot, config: dict | str, rate_hz: float | None) -> ControllerConfig:
    """config/controller.yaml for `robot`, its rate replaced by `rate_hz` [Hz] if given."""
    settings = load_controller_settings(config)
    if rate_hz is not None:
        settings = dataclasses.replace(settings, rate_hz=float(rate_hz))
    return ControllerConfig.from_yaml(robot, settings)
