"""The schema of config/controller.yaml: joint controller, mode switcher, joystick and teleop gait.

The YAML holds every value (no defaults here); `load_controller_settings()` checks it. Units: s, rad,
rad/s, N m, m, m/s, rad/s.
"""
from __future__ import annotations

from dataclasses import dataclass

from roloma_planner.schema import ConfigFile

SAFE_STAND_ARM = ("hold", "parked", "standing")


@dataclass(frozen=True)
class GainGroup:
    """PD gains of a joint group: scalars or one per joint; `joints` lists full joint names (else the
    group's name is a leg-joint suffix, matched as <LEG>_<suffix>)."""

    kp: float | list[float]
    kd: float | list[float]
    joints: list[str] | None = None


@dataclass(frozen=True)
class References:
    """How timed reference samples are buffered, checked and held (see JointController)."""

    RETIRED = {"timing": "samples always apply at their stamp (robot time); see references.max_lead",
               "late_tolerance": "samples always apply at their stamp (robot time); see references.max_lead"}
    max_lead: float            # [s] samples stamped further ahead of the controller's clock are rejected
    max_buffer: int            # samples waiting for their time, at most
    hold_timeout: float        # [s] no new sample: hold the last position after this long
    stand_timeout: float       # [s] ... and blend to the safe stand after this long
    max_step: float            # [rad] larger jumps are reached by a rate-limited transition
    transition_speed: float    # [rad/s]
    min_blend_time: float      # [s]
    max_abs_position: float    # [rad]
    max_abs_velocity: float    # [rad/s]
    max_abs_effort: float      # [N m]


@dataclass(frozen=True)
class SafeStand:
    arm: str                   # hold | parked | standing

    def check(self) -> str:
        return "" if self.arm in SAFE_STAND_ARM else f"arm '{self.arm}' is not {'|'.join(SAFE_STAND_ARM)}"


@dataclass(frozen=True)
class Modes:
    """The mode switcher (teleop / autonomous) and when a task ends."""

    initial: str                       # teleop | autonomous
    complete_after: float | None       # [s] after the last sample a task counts as done (None: never)
    auto_start_on_reference: bool      # a sample 0 of a new trajectory starts a task
    fall_tilt_deg: float               # [deg] base tilt at which the robot counts as fallen
    fall_base_height_m: float          # [m] base height below which the robot counts as fallen

    def check(self) -> str:
        return "" if self.initial in ("teleop", "autonomous") else f"initial '{self.initial}' is not teleop|autonomous"


@dataclass(frozen=True)
class Axis:
    axis: int                  # index into sensor_msgs/Joy axes
    scale: float               # command per unit deflection [m/s or rad/s]


@dataclass(frozen=True)
class Joystick:
    """sensor_msgs/Joy mapping: command = scale * axes[axis] (deadband applied); buttons by index."""

    axes: dict[str, Axis]      # vx, vy, yaw_rate
    deadband: float
    timeout: float             # [s] no Joy message for this long: command zero
    buttons: dict[str, int]    # mode name -> button index

    def check(self) -> str:
        unknown = sorted(set(self.axes) - {"vx", "vy", "yaw_rate"})
        return f"axes: unknown command '{unknown[0]}' (vx, vy, yaw_rate)" if unknown else ""


@dataclass(frozen=True)
class Gait:
    """The teleop trot (roloma_sim.control.gait.TeleopGait)."""

    period: float              # [s] one trot cycle
    duty: float                # stance fraction of each leg, in (0.5, 1)
    step_height: float         # [m]
    base_height: float | None  # [m] base above the ground while walking (None: standing height)
    stance_width_extra: float  # [m] lateral foot offset added to the standing footprint
    centre_on_com: bool        # shift the footprint under the centre of mass (arm parked)
    k_velocity: float          # [s] Raibert foot placement gain
    k_attitude: float          # [-] roll/pitch feedback: feet placed for the base turned past the desired by this x error
    max_accel: float           # [m/s^2] command rate limit
    stop_after: float          # [s] of zero command before the legs stop stepping
    ik_iterations: int         # Newton steps per tick (warm-started)

    def check(self) -> str:
        if not 0.5 < self.duty < 1.0:
            return f"duty {self.duty} must be in (0.5, 1): the trot needs all-stance windows"
        return ""


@dataclass(frozen=True)
class ControllerSettings(ConfigFile):
    """config/controller.yaml."""

    FILE = "controller"

    rate_hz: float             # [Hz] the control loop's rate, and the reference stream's
    gains: dict[str, GainGroup]
    effort_limit_scale: float  # torque limits = URDF effort limits x this
    references: References
    safe_stand: SafeStand
    modes: Modes
    joystick: Joystick
    gait: Gait

    def check(self) -> str:
        return "" if self.rate_hz > 0 else f"rate_hz must be > 0, got {self.rate_hz}"


load_controller_settings = ControllerSettings.load
