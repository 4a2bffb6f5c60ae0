"""The 400 Hz joint controller: feed-forward torque plus joint PD, the same law for every joint.

    tau = clamp(tau_ff + kp (q_ref - q) + kd (v_ref - v), -tau_max, +tau_max)

Pure logic (numpy only; no MuJoCo, no ROS, no clocks of its own): the caller passes the time and the
measured joint state at each tick and gets the torques, like a ros2_control controller between the
hardware interface (roloma_sim.simulator) and the reference sources (a planned trajectory streamed as
samples, or the teleop gait).

References are `roloma_sim.control.reference.JointReferenceSample`s (joint names, position, velocity, effort
= feed-forward torque, stamp, index/count/trajectory id). `set_reference` validates a sample: its names
must be exactly the controller's joints (any order; it is permuted), arrays must have matching lengths
(velocity/effort may be empty = zero), all finite and within sanity bounds; otherwise it is rejected,
counted (`counters["rejected"]`) and the reason is kept in `last_rejection` and `events`.

Timing: one clock, the robot's (simulation time). Every sample carries the time at which it applies
(its stamp) and the controller applies it then, whatever the wall clock does:
- accepted samples wait in a short buffer (at most `max_lead` s ahead of now, `max_buffer` samples)
  and each becomes the reference at the first tick at or after its stamp; between two consecutive
  samples of a trajectory position and velocity are interpolated linearly, the torque is held;
- a sample that arrives after its stamp is late: rejected and counted (`counters["late"]`); the
  stream then looks like a lost stream (below) until samples arrive in time again;
- without a sample in force for `hold_timeout` s the last one is held (its velocity replaced by zero);
- after `stand_timeout` s the reference blends (quintic, `min_blend_time` or slower at
  `transition_speed`) to the safe stand: legs standing, arm held (configurable), with the
  feed-forward torques of that stand (`stand_feedforward`, e.g. `StandFeedforward`);
- a sample farther than `max_step` from the applied reference (e.g. the first sample of a trajectory
  that does not start where the robot is) is approached by a rate-limited transition, never a jump.
`set_direct` (the teleop gait) bypasses the buffer: the reference applies at once.
"""
from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np

from roloma_planner.trajectory import smooth_step
from roloma_sim.control.reference import JointReferenceSample
from roloma_sim.control.settings import ControllerSettings, GainGroup, References, load_controller_settings

# statuses of the reference generator inside the controller
STAND = "stand"                  # holding a stand pose (start-up, after a blend); no stream expected
TRACKING = "tracking"            # following fresh samples
HOLDING = "holding"              # samples stopped: holding the last position
TRANSITION = "transition"        # rate-limited approach to a far-away new sample
BLEND_TO_STAND = "blend_to_stand"  # stream timed out: blending to the safe stand
STAMP_EPS = 1e-6                 # [s] a stamp this close to now is on time


# ---- configuration --------------------------------------------------------------------------------------
@dataclass
class ControllerConfig:
    """Gains, limits and timeouts as arrays in `joint_names` order (the robot's joints, Pinocchio order),
    built from the typed `ControllerSettings` of config/controller.yaml (the only defaults)."""

    joint_names: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    tau_max: np.ndarray            # [N m]
    settings: ControllerSettings = field(repr=False)

    @property
    def rate_hz(self) -> float:
        return self.settings.rate_hz

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    def __getattr__(self, name: str):
        # the reference limits and timeouts (max_lead, hold_timeout, ...) read as attributes
        refs = self.__dict__.get("settings")
        if refs is not None and name in References.__dataclass_fields__:
            return getattr(refs.references, name)
        raise AttributeError(name)

    @classmethod
    def from_yaml(cls, robot, config: dict | str | ControllerSettings = "controller") -> "ControllerConfig":
        """From config/controller.yaml (a name, a path, a loaded dict or settings) for `robot`."""
        st = config if isinstance(config, ControllerSettings) else load_controller_settings(config)
        names = tuple(robot.joint_names)
        kp, kd = _gain_arrays(robot, st.gains)
        return cls(joint_names=names, kp=kp, kd=kd,
                   tau_max=np.asarray(robot.tau_max, dtype=float) * st.effort_limit_scale, settings=st)


def _gain_arrays(robot, gains: dict[str, GainGroup]) -> tuple[np.ndarray, np.ndarray]:
    """(kp, kd) per joint from the gain groups; every joint must get both, all >= 0."""
    names = tuple(robot.joint_names)
    kp = np.full(len(names), np.nan)
    kd = np.full(len(names), np.nan)
    for group, g in gains.items():
        members = list(g.joints) if g.joints is not None else [f"{leg}_{group}" for leg in robot.legs]
        for value, arr in ((g.kp, kp), (g.kd, kd)):
            val = np.broadcast_to(np.asarray(value, dtype=float), (len(members),))
            for j, x in zip(members, val):
                if j not in names:
                    raise ValueError(f"controller config: gain group '{group}' names unknown joint '{j}'")
                arr[names.index(j)] = x
    missing = [n for n, a, b in zip(names, kp, kd) if not (np.isfinite(a) and np.isfinite(b))]
    if missing:
        raise ValueError(f"controller config: no gains for joints {missing}")
    if (kp < 0).any() or (kd < 0).any():
        raise ValueError("controller config: gains must be >= 0")
    return kp, kd


# ---- references --------------------------------------------------------------------------------------------
@dataclass
class Reference:
    """A validated reference in controller joint order."""

    q: np.ndarray
    v: np.ndarray
    tau_ff: np.ndarray
    stamp: float = 0.0
    index: int = 0
    count: int = 0
    trajectory_id: str = ""

    def copy(self) -> "Reference":
        return Reference(self.q.copy(), self.v.copy(), self.tau_ff.copy(), self.stamp, self.index, self.count,
                         self.trajectory_id)


class ReferenceRejected(ValueError):
    """A reference sample that the controller refuses (wrong names, lengths, NaN, out of bounds, late)."""


def _check_late(stamp: float, now: float) -> None:
    if stamp < now - STAMP_EPS:
        raise ReferenceRejected(f"late: stamp {stamp:.4f} s is {now - stamp:.4f} s before now")


def validate_sample(sample: JointReferenceSample, config: ControllerConfig, now: float | None = None) -> Reference:
    """The sample as a `Reference` in controller order, or ReferenceRejected with the reason.

    Stateless (safe to call from any thread)."""
    names = list(sample.names)
    expected = config.joint_names
    in_order = tuple(names) == expected                 # the common case: no permutation needed
    if not in_order:
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ReferenceRejected(f"duplicate joint names {dup}")
        known = set(expected)
        unknown = [n for n in names if n not in known]
        given = set(names)
        missing = [n for n in expected if n not in given]
        if unknown or missing:
            parts = []
            if unknown:
                parts.append(f"unknown joints {unknown}")
            if missing:
                parts.append(f"missing joints {missing[:4]}{'...' if len(missing) > 4 else ''}")
            raise ReferenceRejected("; ".join(parts))
    n = len(names)
    arrays = {}
    for key, attr in (("position", sample.position), ("velocity", sample.velocity), ("effort", sample.effort)):
        a = np.asarray(attr if attr is not None else [], dtype=float).ravel()
        if a.size == 0 and key != "position":
            a = np.zeros(n)
        if a.size != n:
            raise ReferenceRejected(f"{key} has {a.size} entries for {n} joint names")
        if not np.isfinite(a).all():
            bad = [names[i] for i in np.nonzero(~np.isfinite(a))[0][:3]]
            raise ReferenceRejected(f"non-finite {key} (NaN/inf) for {bad}")
        arrays[key] = a
    for key, lim in (("position", config.max_abs_position), ("velocity", config.max_abs_velocity),
                     ("effort", config.max_abs_effort)):
        a = arrays[key]
        worst = max(float(a.max()), -float(a.min())) if a.size else 0.0
        if worst > lim:
            raise ReferenceRejected(f"{key} magnitude {worst:.3g} beyond the sanity bound {lim:.3g}")
    stamp = float(sample.t) if sample.t is not None else 0.0
    if not math.isfinite(stamp):
        raise ReferenceRejected("non-finite stamp")
    if now is not None:
        _check_late(stamp, now)
    if now is not None and stamp > now + config.max_lead:
        raise ReferenceRejected(f"stamp {stamp:.4f} s is {stamp - now:.3f} s ahead of now "
                                f"(at most {config.max_lead} s)")
    if in_order:
        return Reference(arrays["position"].copy(), arrays["velocity"].copy(), arrays["effort"].copy(), stamp,
                         int(sample.index), int(sample.count), str(sample.trajectory_id))
    pos = {n: i for i, n in enumerate(names)}
    perm = [pos[j] for j in expected]
    return Reference(arrays["position"][perm], arrays["velocity"][perm], arrays["effort"][perm], stamp,
                     int(sample.index), int(sample.count), str(sample.trajectory_id))


# ---- the controller -------------------------------------------------------------------------------------------
@dataclass
class Event:
    t: float
    kind: str            # "rejected", "status", "transition", ...
    message: str


class JointController:
    """Joint PD + feed-forward at `config.rate_hz` with reference supervision (see module docstring).

    stand_q: (18,) the safe stand (legs; the arm part is used if safe_stand_arm = "standing");
    parked_q: (18,) arm parked pose (used if safe_stand_arm = "parked"); stand_feedforward(q18) -> (18,)
    torques holding the robot at joint configuration q18 on four feet (None: zero feed-forward);
    arm_indices: indices of the arm joints in `config.joint_names`.
    """

    def __init__(self, config: ControllerConfig, stand_q: np.ndarray, arm_indices: Sequence[int],
                 stand_feedforward: Callable[[np.ndarray], np.ndarray] | None = None,
                 parked_q: np.ndarray | None = None):
        self.config = config
        n = len(config.joint_names)
        self.n = n
        self.stand_q = np.asarray(stand_q, dtype=float).copy()
        self.parked_q = self.stand_q.copy() if parked_q is None else np.asarray(parked_q, dtype=float).copy()
        self.arm = np.zeros(n, dtype=bool)
        self.arm[list(arm_indices)] = True
        self.stand_feedforward = stand_feedforward
        self.counters = {"accepted": 0, "rejected": 0, "late": 0, "missing": 0, "transitions": 0, "stand_blends": 0,
                         "ticks": 0, "saturated_ticks": 0}
        self.last_rejection = ""
        self.events: list[Event] = []
        self.max_events = 200
        self.status = STAND
        self.tau = np.zeros(n)
        self.at_limit = np.zeros(n, dtype=bool)
        self.applied = Reference(self.stand_q.copy(), np.zeros(n), self._ff(self.stand_q))
        self._queue: collections.deque[Reference] = collections.deque()   # accepted, waiting for their stamp
        self._latest: Reference | None = None     # the sample in force (stamp <= now)
        self._next: Reference | None = None       # the one after it (interpolation), if buffered
        self._rx_t = -math.inf                    # stamp of the sample in force
        self._consumed = True
        self._blend: dict | None = None           # blend / transition state
        self._t = 0.0

    # ---- helpers -----------------------------------------------------------------------------------------
    def _ff(self, q: np.ndarray) -> np.ndarray:
        if self.stand_feedforward is None:
            return np.zeros(self.n)
        return np.asarray(self.stand_feedforward(q), dtype=float).copy()

    def _event(self, t: float, kind: str, message: str) -> None:
        self.events.append(Event(t, kind, message))
        if len(self.events) > self.max_events:
            del self.events[: len(self.events) - self.max_events]

    def drain_events(self) -> list[Event]:
        ev, self.events = self.events, []
        return ev

    def _set_status(self, t: float, status: str, why: str = "") -> None:
        if status != self.status:
            self._event(t, "status", f"{self.status} -> {status}" + (f" ({why})" if why else ""))
            self.status = status

    # ---- inputs --------------------------------------------------------------------------------------------
    def reset(self, q_ref: np.ndarray, tau_ff: np.ndarray | None = None, t: float = 0.0) -> None:
        """Stand at `q_ref` (18) with feed-forward `tau_ff` (default stand_feedforward(q_ref))."""
        q_ref = np.asarray(q_ref, dtype=float).copy()
        ff = self._ff(q_ref) if tau_ff is None else np.asarray(tau_ff, dtype=float).copy()
        self.applied = Reference(q_ref, np.zeros(self.n), ff)
        self._latest, self._next, self._blend, self._consumed = None, None, None, True
        self._queue.clear()
        self._rx_t = -math.inf
        self.status = STAND
        self._t = t

    def set_reference(self, sample: JointReferenceSample | Reference, now: float | None = None) -> bool:
        """Offer a timed sample (validated unless it is already a `Reference`): it applies at its stamp.
        False if rejected (invalid, late, too far ahead, out of order, buffer full)."""
        now = self._t if now is None else float(now)
        try:
            if isinstance(sample, Reference):
                ref = sample
                _check_late(ref.stamp, now)
            else:
                ref = validate_sample(sample, self.config, now)
            q = self._queue
            if q and ref.index == 0 and ref.trajectory_id != q[-1].trajectory_id:
                q.clear()                              # a new trajectory replaces the buffered one
            if q and ref.stamp <= q[-1].stamp + STAMP_EPS:
                raise ReferenceRejected(f"out of order: stamp {ref.stamp:.4f} s is not after the last buffered "
                                        f"sample's {q[-1].stamp:.4f} s")
            if len(q) >= self.config.max_buffer:
                raise ReferenceRejected(f"buffer full ({self.config.max_buffer} samples waiting)")
        except ReferenceRejected as e:
            self.reject(str(e), now)
            return False
        self.counters["accepted"] += 1
        last = self._queue[-1] if self._queue else self._latest
        if last is not None and ref.trajectory_id == last.trajectory_id and ref.index > last.index + 1:
            self.counters["missing"] += ref.index - last.index - 1      # samples of the stream never offered
        self._queue.append(ref)
        return True

    def set_direct(self, ref: Reference, now: float | None = None) -> None:
        """A reference that applies at once (the teleop gait, every tick); drops buffered samples."""
        now = self._t if now is None else float(now)
        self._queue.clear()
        self._next = None
        self._latest = ref
        self._rx_t = now
        self._consumed = False

    def reject(self, reason: str, now: float | None = None) -> None:
        """Count a rejected sample (also used by callers that validate themselves)."""
        now = self._t if now is None else now
        self.counters["rejected"] += 1
        if reason.startswith("late"):
            self.counters["late"] += 1
        self.last_rejection = reason
        self._event(now, "rejected", reason)

    def _advance(self, t: float) -> None:
        """The buffered samples whose time has come: the newest becomes the sample in force."""
        q = self._queue
        while q and q[0].stamp <= t + STAMP_EPS:
            self._latest = q.popleft()
            self._rx_t = self._latest.stamp
            self._consumed = False
        self._next = q[0] if q else None

    def _interpolated(self, t: float) -> Reference:
        """The sample in force, position and velocity interpolated towards the next one of the same trajectory."""
        a, b = self._latest, self._next
        if b is None or b.trajectory_id != a.trajectory_id or b.index != a.index + 1 or b.stamp <= a.stamp \
                or t <= a.stamp + STAMP_EPS:
            return a
        w = min(1.0, (t - a.stamp) / (b.stamp - a.stamp))
        ref = a.copy()
        ref.q = a.q + w * (b.q - a.q)
        ref.v = a.v + w * (b.v - a.v)
        return ref

    # ---- the reference actually applied ------------------------------------------------------------------
    def _start_blend(self, t: float, target_q: np.ndarray, target_ff: np.ndarray, kind: str) -> None:
        a = self.applied
        dq = float(np.max(np.abs(target_q - a.q))) if self.n else 0.0
        T = max(self.config.min_blend_time if kind == BLEND_TO_STAND else 0.0,
                1.875 * dq / max(self.config.transition_speed, 1e-6), self.config.dt)
        # 1.875 = peak of the quintic's derivative: keeps the peak speed at transition_speed
        self._blend = {"t0": t, "T": T, "q0": a.q.copy(), "ff0": a.tau_ff.copy(), "q1": target_q.copy(),
                       "ff1": target_ff.copy(), "kind": kind}

    def _stand_target(self) -> np.ndarray:
        q = self.stand_q.copy()
        mode = self.config.settings.safe_stand.arm
        if mode == "hold":
            q[self.arm] = self.applied.q[self.arm]
        elif mode == "parked":
            q[self.arm] = self.parked_q[self.arm]
        return q

    def _reference_at(self, t: float) -> Reference:
        cfg = self.config
        self._advance(t)
        fresh = not self._consumed
        if fresh:
            self._consumed = True
            new = self._latest
            if self.status in (TRANSITION,):
                self._blend["q1"], self._blend["ff1"] = new.q.copy(), new.tau_ff.copy()
                self._blend["v1"] = new.v.copy()
            elif float(np.max(np.abs(new.q - self.applied.q))) > cfg.max_step:
                self.counters["transitions"] += 1
                self._event(t, "transition", f"sample {new.index} of '{new.trajectory_id}' is "
                            f"{np.max(np.abs(new.q - self.applied.q)):.3f} rad away: rate-limited transition")
                self._start_blend(t, new.q, new.tau_ff, TRANSITION)
                self._blend["v1"] = new.v.copy()
                self._set_status(t, TRANSITION, "far sample")
            else:
                self._blend = None
                self._set_status(t, TRACKING, "samples arriving")
                return self._interpolated(t)
        age = t - self._rx_t
        if self.status == TRANSITION:
            b = self._blend
            s, ds = smooth_step((t - b["t0"]) / b["T"])
            q = b["q0"] + s * (b["q1"] - b["q0"])
            v = ds / b["T"] * (b["q1"] - b["q0"]) + s * b.get("v1", 0.0)
            ff = b["ff0"] + s * (b["ff1"] - b["ff0"])
            if t - b["t0"] >= b["T"]:
                self._blend = None
                self._set_status(t, TRACKING, "transition done")
            ref = self._latest.copy()
            ref.q, ref.v, ref.tau_ff = q, v, ff
            if age > cfg.stand_timeout:      # the stream died during the transition
                self.applied = ref
                self._begin_stand_blend(t, age)
                return self._blend_ref(t)
            return ref
        if self.status in (TRACKING, HOLDING):
            if age > cfg.stand_timeout:
                self._begin_stand_blend(t, age)
                return self._blend_ref(t)
            if age > cfg.hold_timeout:
                self._set_status(t, HOLDING, f"no sample for {age:.3f} s")
                ref = self.applied.copy()
                ref.v = np.zeros(self.n)
                return ref
            return self._interpolated(t) if self.status == TRACKING else self.applied
        if self.status == BLEND_TO_STAND:
            return self._blend_ref(t)
        return self.applied          # STAND

    def _begin_stand_blend(self, t: float, age: float) -> None:
        self.counters["stand_blends"] += 1
        q1 = self._stand_target()
        self._start_blend(t, q1, self._ff(q1), BLEND_TO_STAND)
        self._set_status(t, BLEND_TO_STAND, f"no sample for {age:.3f} s")

    def _blend_ref(self, t: float) -> Reference:
        b = self._blend
        s, ds = smooth_step((t - b["t0"]) / b["T"])
        ref = Reference(b["q0"] + s * (b["q1"] - b["q0"]), ds / b["T"] * (b["q1"] - b["q0"]),
                        b["ff0"] + s * (b["ff1"] - b["ff0"]))
        if t - b["t0"] >= b["T"]:
            self._blend = None
            ref.v = np.zeros(self.n)
            self._set_status(t, STAND, "reached the safe stand")
        return ref

    # ---- the tick -------------------------------------------------------------------------------------------
    def update(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Torques (18) for measured joint positions q and velocities v at controller time t."""
        self._t = t
        ref = self._reference_at(t)
        self.applied = ref
        cfg = self.config
        tau = ref.tau_ff + cfg.kp * (ref.q - q) + cfg.kd * (ref.v - v)
        lim = cfg.tau_max
        self.at_limit = np.abs(tau) > lim           # per joint: the command was clipped this tick
        if self.at_limit.any():
            self.counters["saturated_ticks"] += 1
            tau = np.clip(tau, -lim, lim)
        self.counters["ticks"] += 1
        self.tau = tau
        return tau

    @property
    def last_sample(self) -> Reference | None:
        """The sample in force (the newest whose stamp has come)."""
        return self._latest

    @property
    def buffered(self) -> int:
        """Samples waiting for their time."""
        return len(self._queue)

    @property
    def stream_age(self) -> float:
        """[s] since the stamp of the sample in force (inf if none)."""
        return self._t - self._rx_t

    def summary(self) -> dict:
        return {"status": self.status, **self.counters, "buffered": len(self._queue),
                "last_rejection": self.last_rejection}


# ---- stand feed-forward (Pinocchio) ------------------------------------------------------------------------
class StandFeedforward:
    """tau_ff(q18): joint torques holding the robot still on its four feet at joint configuration q18
    with a level base (`roloma_planner.model.statics.static_torques_forces`). Cached per configuration."""

    def __init__(self, robot, base_q: np.ndarray | None = None):
        self.robot = robot
        self.base = (robot.q_standing[:7] if base_q is None else np.asarray(base_q, dtype=float)[:7]).copy()
        self._cache: dict[bytes, np.ndarray] = {}

    def __deepcopy__(self, memo):      # stateless apart from its cache: share it (snapshots copy controllers)
        return self

    def __call__(self, q18: np.ndarray) -> np.ndarray:
        from roloma_planner.model.statics import static_torques_forces

        q18 = np.asarray(q18, dtype=float)
        key = np.round(q18, 6).tobytes()
        if key not in self._cache:
            if len(self._cache) > 256:
                self._cache.clear()
            q = np.concatenate([self.base, q18])
            tau, _ = static_torques_forces(self.robot, q, np.ones((1, len(self.robot.foot_frames)), dtype=bool))
            self._cache[key] = tau[0]
        return self._cache[key].copy()


def make_controller(robot, config: dict | str = "controller", stand_q: np.ndarray | None = None,
                    feedforward: bool = True) -> JointController:
    """A JointController for `robot` with gains from config/controller.yaml, standing at `stand_q`
    (18; default the teleop pose: legs standing, arm parked) with static feed-forward."""
    cfg = ControllerConfig.from_yaml(robot, config)
    stand = np.asarray(robot.q_arm_parked if stand_q is None else stand_q, dtype=float)
    legs_stand = robot.q_standing[7:].copy()
    legs_stand[robot.arm_joint_indices] = stand[robot.arm_joint_indices]
    ctrl = JointController(cfg, legs_stand, robot.arm_joint_indices,
                           StandFeedforward(robot) if feedforward else None, parked_q=robot.q_arm_parked)
    ctrl.reset(stand)
    return ctrl
