"""The schema of config/system.yaml: the running system's names, and the nodes' settings.

`roloma_planner.ros.names` is the one place the nodes, the launcher, the operator tools, replay and the
tests take topic and service names from (`names.topics()`, `names.services()`). The YAML holds every
value; `load_system_settings()` checks it (unknown or missing keys are errors). Units: s, Hz, MiB.
"""
from __future__ import annotations

from dataclasses import dataclass

from roloma_planner.schema import ConfigFile


@dataclass(frozen=True)
class Topics:
    """Topic names ({prop} is a prop's name)."""

    joint_states: str
    odom: str
    mode: str
    mode_request: str
    reference: str
    trajectory: str
    whole_body_trajectory: str
    suf: str
    suf_markers: str
    progress: str
    execute: str
    streamer_status: str
    planner_status: str
    mocap: str
    mocap_in_base: str
    prop_joints: str
    terrain: str
    joy: str
    cmd_vel: str
    host_latency: str
    sim_outcome: str
    sim_status: str
    sim_events: str
    task_outcome: str
    clock: str
    tf: str
    tf_static: str
    robot_description: str
    diagnostics: str
    rosout: str


@dataclass(frozen=True)
class Services:
    """Service and action names ({task} is a task's name)."""

    task: str
    plan: str
    analyze: str
    run_task: str              # the action (roloma_msgs/action/RunTask)
    set_autonomous: str
    start_task: str
    abort: str
    grasp: str
    release: str
    stream_stop: str


@dataclass(frozen=True)
class HostMonitor:
    enabled: bool
    period_us: int             # [µs] wake-up period of the witness thread on each CPU
    threshold_us: int          # [µs] later wake-ups are reported as silent intervals


@dataclass(frozen=True)
class SimulatorNode:
    """The simulator node (its ROS parameters; rates in Hz, 0 = the config's)."""

    RUNTIME = ("real_time_factor", "mocap_noise_position", "mocap_noise_rotation")
    RANGES = {"real_time_factor": (0.01, 100.0), "physics_rate_hz": (0.0, 1e5), "control_rate_hz": (0.0, 1e4),
              "joint_state_rate_hz": (0.0, 1e4), "mocap_rate_hz": (0.1, 1e4), "status_rate_hz": (0.1, 1e3),
              "clock_rate_hz": (0.1, 1e4), "tf_rate_hz": (0.1, 1e4), "mocap_noise_position": (0.0, 1.0),
              "mocap_noise_rotation": (0.0, 1.0), "rtf_window_s": (0.5, 600.0), "pace_period_s": (0.001, 1.0)}
    task: str
    props: bool
    layout: str                    # task | facility
    start_x: float                 # [m] where the robot starts, standing on the terrain
    start_y: float                 # [m]
    start_yaw_deg: float           # [deg]
    initial_mode: str
    controller_config: str
    physics_rate_hz: float
    control_rate_hz: float
    joint_state_rate_hz: float
    mocap_rate_hz: float
    status_rate_hz: float
    clock_rate_hz: float
    tf_rate_hz: float
    publish_clock: bool
    mocap_noise_position: float    # [m]
    mocap_noise_rotation: float    # [rad]
    seed: int
    realtime: bool
    rtf_window_s: float
    pace_period_s: float
    reference_topic: str
    joy_topic: str
    cmd_vel_topic: str
    real_time_factor: float    # simulated seconds per wall second

    def check(self) -> str:
        return "" if self.layout in ("task", "facility") else f"layout must be task or facility, not {self.layout!r}"


@dataclass(frozen=True)
class Planner:
    """The planner node and its streamer (times marked sim are simulated seconds)."""

    RETIRED = {"stream_rate_hz": "the reference stream runs at the controller's rate: config/controller.yaml rate_hz"}
    RUNTIME = ("stream_lookahead_s", "stream_start_delay_s", "default_objective", "default_rate_hz",
               "max_start_speed", "rest_timeout", "state_timeout", "state_first_timeout", "execution_timeout",
               "solve_time_limit_s", "solve_memory_limit_mb", "progress_every", "library")
    RANGES = {"stream_lookahead_s": (0.02, 1.9), "stream_start_delay_s": (0.0, 5.0), "default_rate_hz": (0.0, 1000.0),
              "max_start_speed": (0.0, 10.0), "rest_timeout": (0.0, 600.0), "state_timeout": (0.1, 60.0),
              "state_first_timeout": (0.1, 120.0), "execution_timeout": (1.0, 3600.0),
              "solve_time_limit_s": (0.1, 3600.0), "solve_memory_limit_mb": (256.0, 1e6), "progress_every": (1, 10000)}
    stream_lookahead_s: float      # [s, sim] samples are sent this far ahead of the sim clock
    stream_start_delay_s: float    # [s, sim] the first sample applies this long after the clock seen
    default_objective: str         # baseline | robust | none
    default_rate_hz: float         # [Hz] <= 0: the task's own default
    max_start_speed: float         # [m/s, rad/s] the robot must be at rest to plan from its state
    rest_timeout: float            # [s, sim]
    state_timeout: float           # [s, wall] the latest state older than this: no state
    state_first_timeout: float     # [s, wall] a request waits this long for the first state / mocap messages
    mocap_props: dict[str, str]    # task -> the prop whose motion-capture pose is its target ("" none)
    execution_timeout: float       # [s, sim] after the trajectory's end
    solve_time_limit_s: float      # [s, wall]
    solve_memory_limit_mb: float   # [MiB]
    progress_every: int            # publish every n-th solver iteration
    library: str                   # behaviour library to serve requests from ("" off, "default": library.yaml's)


@dataclass(frozen=True)
class SystemSettings(ConfigFile):
    """config/system.yaml."""

    FILE = "system"

    domain_id: int
    topics: Topics
    services: Services
    host_monitor: HostMonitor
    simulator: SimulatorNode
    planner: Planner


load_system_settings = SystemSettings.load
