"""The robot's control loop: what runs at 400 Hz on the robot, between reading the state and writing torques.

No MuJoCo and no ROS here: the simulator (`roloma_sim.simulator.Simulator`) is one hardware that calls
`ControlLoop.tick(t, q, v)` every control period and writes the torques it returns; a real robot's
hardware interface would do the same. The loop owns

- the joint controller (`JointController`: PD + feed-forward, timed reference samples),
- the mode manager (`ModeManager`: teleop / autonomous, task start / completion / failure / abort),
- the teleop trot (`TeleopGait`) and the joystick mapping (config/controller.yaml `joystick`),
- fall detection (base tilt, base height) and the reference counters.

Inputs from other threads (`submit_reference`, `submit_joy`, `set_command`) only enqueue; everything else
runs in the thread that ticks (or with the hardware's lock held). States are in Pinocchio convention:
q = [p (3, world, m), quat (x, y, z, w), joints (rad)], v = [v_lin (base), omega (base), joint rates].
"""
from __future__ import annotations

import collections
import contextlib
import math
from typing import Callable, Sequence

import numpy as np

from roloma_sim.control.controller import BLEND_TO_STAND, ControllerConfig, JointController, Reference, \
    ReferenceRejected, StandFeedforward, validate_sample
from roloma_sim.control.gait import Command, TeleopGait, joy_to_command
from roloma_sim.control.modes import AUTONOMOUS, TELEOP, ModeManager, Transition
from roloma_sim.control.reference import JointReferenceSample


def tilt_of(q: np.ndarray) -> float:
    """[rad] angle between the base z axis and the world z axis (Pinocchio q)."""
    x, y, z, w = (float(c) for c in q[3:7])
    zz = 1 - 2 * (x * x + y * y) / (x * x + y * y + z * z + w * w)
    return float(math.acos(max(-1.0, min(1.0, zz))))


class ControlLoop:
    """Controller + mode manager + teleop gait for `robot` (a RobotDescription), ticked by a hardware.

    config: the controller configuration (`ControllerConfig`, from config/controller.yaml); mode: the
    initial mode (default: the config's); q0: the configuration the robot starts in (25);
    read_state: () -> (q, v) of the hardware now (used when a mode changes between ticks);
    log: (message, level) -> None, the hardware's event log; terrain: what the gait walks on
    (`roloma_planner.model.terrain.Terrain`, default flat ground; the simulator passes its scene's).
    """

    def __init__(self, robot, config: ControllerConfig, q0: np.ndarray, *, mode: str | None = None,
                 read_state: Callable[[], tuple[np.ndarray, np.ndarray]] | None = None,
                 log: Callable[[str, str], None] | None = None, terrain=None):
        self.robot = robot
        self.config = config
        modes_cfg = config.settings.modes
        self.modes = ModeManager.from_config(modes_cfg)
        if mode is not None:
            self.modes = ModeManager(initial=mode, complete_after=self.modes.complete_after,
                                     auto_start_on_reference=self.modes.auto_start_on_reference)
        self.fall_tilt = math.radians(modes_cfg.fall_tilt_deg)
        self.fall_height = modes_cfg.fall_base_height_m
        self.joystick = config.settings.joystick
        self.controller = JointController(config, robot.q_standing[7:].copy(), robot.arm_joint_indices,
                                          StandFeedforward(robot), parked_q=robot.q_arm_parked)
        self.controller.reset(np.asarray(q0, dtype=float)[7:])
        self.gait = TeleopGait(robot, config.settings.gait, config.transition_speed, terrain)
        self._read_state = read_state
        self._log = log or (lambda msg, level="info": None)
        self.transition_hooks: list[Callable[[Transition], None]] = []   # before the loop reacts
        self.modes.listeners.append(self._on_mode_change)
        self.inbox: collections.deque = collections.deque(maxlen=4096)
        self.joy_inbox: collections.deque = collections.deque(maxlen=64)
        self.command = Command()
        self.command_t = -math.inf
        self.fell = False
        self.ticks = 0
        self.counters = {"references_submitted": 0, "references_accepted": 0, "references_rejected": 0,
                         "references_refused": 0, "joy_messages": 0}
        # the state of the last tick (until the first: the hardware's now, else q0 at rest)
        self.q, self.v = read_state() if read_state is not None else (np.asarray(q0, dtype=float).copy(),
                                                                       np.zeros(robot.nv))
        if self.modes.mode == TELEOP:
            self.gait.activate(0.0, self.q, self.controller.applied.q)

    @property
    def mode(self) -> str:
        return self.modes.mode

    # ---- inputs (any thread) -------------------------------------------------------------------------
    def submit_reference(self, sample: JointReferenceSample, now: float, lock=None) -> tuple[bool, str]:
        """Offer a reference sample at time `now` [s]; validated at once, used at the next tick.
        Returns (accepted, reason); a rejected sample is counted and logged (the controller's record of
        it is updated holding `lock`, the ticking thread's, if given)."""
        self.counters["references_submitted"] += 1
        try:
            ref = validate_sample(sample, self.config, now)
        except ReferenceRejected as e:
            self.counters["references_rejected"] += 1
            with lock or contextlib.nullcontext():
                self.controller.reject(str(e), now)
            self._log(f"reference rejected (sample {sample.index} of '{sample.trajectory_id}'): {e}", "warn")
            return False, str(e)
        self.inbox.append(ref)
        return True, ""

    def submit_joy(self, axes: Sequence[float], buttons: Sequence[int] = ()) -> None:
        """A sensor_msgs/Joy-like input (axes, buttons), mapped with config/controller.yaml `joystick`."""
        self.counters["joy_messages"] += 1
        self.joy_inbox.append((list(axes), list(buttons)))

    def set_command(self, vx: float = 0.0, vy: float = 0.0, yaw_rate: float = 0.0) -> None:
        """A direct teleop velocity command [m/s, m/s, rad/s] (base frame; same mode rules as the joystick)."""
        self.joy_inbox.append(Command(float(vx), float(vy), float(yaw_rate)))

    # ---- the tick ----------------------------------------------------------------------------------------
    def tick(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """One control period at time t [s] with the measured state (q, v): returns the joint torques [N m]."""
        self.q, self.v = q, v
        self._take_joystick(t)
        self._take_references(t)
        if self.mode == TELEOP and self.gait.active:
            timeout = self.joystick.timeout
            cmd = self.command if t - self.command_t <= timeout else Command()
            self.controller.set_direct(self.gait.update(t, q, v, cmd), t)
        tau = self.controller.update(t, q[7:], v[6:])
        self._log_controller_events()
        self._update_modes(t, q)
        self.ticks += 1
        return tau

    def _take_joystick(self, t: float) -> None:
        while self.joy_inbox:
            item = self.joy_inbox.popleft()
            if isinstance(item, Command):
                cmd, buttons = item, []
            else:
                axes, buttons = item
                cmd = joy_to_command(axes, self.joystick)
            self._handle_buttons(buttons, t)
            if self.modes.accept_joystick():
                self.command, self.command_t = cmd, t

    def _take_references(self, t: float) -> None:
        while self.inbox:
            ref: Reference = self.inbox.popleft()
            ok, why = self.modes.accept_reference(ref.index, ref.count, ref.trajectory_id, t)
            if ok and self.mode == AUTONOMOUS:
                if self.controller.set_reference(ref, t):
                    self.counters["references_accepted"] += 1
                else:
                    self.counters["references_rejected"] += 1
                    self._log(f"reference rejected (sample {ref.index} of '{ref.trajectory_id}'): "
                              f"{self.controller.last_rejection}", "warn")
                continue
            self.counters["references_refused"] += 1
            n = self.counters["references_refused"]
            if n in (1, 10, 100) or n % 1000 == 0:
                self._log(f"reference refused ({n} so far): {why}", "warn")

    def _log_controller_events(self) -> None:
        for ev in self.controller.drain_events():
            if ev.kind == "rejected":
                continue            # already logged by submit_reference
            if ev.kind == "status" and self.mode == TELEOP:
                continue            # the gait's stream: not interesting
            self._log(f"controller: {ev.message}", "warn" if "no sample" in ev.message else "info")

    def _update_modes(self, t: float, q: np.ndarray) -> None:
        """Task progress, completion and failure; fall detection."""
        last = self.controller.last_sample
        if self.mode == AUTONOMOUS and last is not None and self.controller.status == "tracking":
            self.modes.on_applied(last.index, last.count, last.trajectory_id, t)
        tilt = tilt_of(q)
        fallen = tilt > self.fall_tilt or q[2] < self.fall_height
        if fallen and not self.fell:
            self.fell = True
            self._log(f"robot fell (tilt {math.degrees(tilt):.1f} deg, base z {q[2]:.3f} m)", "error")
        self.modes.update(t, fallen=fallen, stream_dead=self.controller.status == BLEND_TO_STAND)

    def _handle_buttons(self, buttons: Sequence[int], t: float) -> None:
        b = self.joystick.buttons
        for mode in (TELEOP, AUTONOMOUS):
            idx = b.get(mode)
            if idx is not None and 0 <= int(idx) < len(buttons) and buttons[int(idx)]:
                if self.mode != mode:
                    self.modes.request(mode, t, "joystick button")

    def _on_mode_change(self, tr: Transition) -> None:
        self._log(f"mode {tr.old} -> {tr.new}: {tr.reason}", "info")
        for hook in self.transition_hooks:
            hook(tr)
        if tr.new == TELEOP:
            q = self._read_state()[0] if self._read_state is not None else self.q
            self.gait.activate(tr.t, q, self.controller.applied.q)
        else:
            self.gait.deactivate()
            # hold where the gait left the robot until samples arrive
            self.controller.reset(self.controller.applied.q, self.controller.applied.tau_ff, tr.t)

    # ---- snapshots ---------------------------------------------------------------------------------------
    def snapshot_state(self) -> dict:
        """The loop's state (to deep-copy): controller, gait, modes, command, counters of ticks."""
        return {"controller": self.controller,
                "gait_state": {k: v for k, v in self.gait.__dict__.items() if k not in ("robot", "model", "data")},
                "modes": (self.modes.mode, self.modes.task, dict(self.modes.counters)),
                "ticks": self.ticks, "command": (self.command, self.command_t), "fell": self.fell}

    def restore_state(self, st: dict) -> None:
        """Undo to a `snapshot_state()` (already deep-copied); drops queued inputs."""
        self.controller = st["controller"]
        self.gait.__dict__.update(st["gait_state"])
        self.modes.mode, self.modes.task, counters = st["modes"]
        self.modes.counters.update(counters)
        self.ticks = st["ticks"]
        self.command, self.command_t = st["command"]
        self.fell = st["fell"]
        self.inbox.clear()
        self.joy_inbox.clear()
