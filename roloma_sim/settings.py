"""The schema of config/sim.yaml: MuJoCo physics, contacts, floor, meshes and rendering.

The YAML holds every value (no defaults here); `load_sim_settings()` checks it. Units: s, m, px, deg.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from roloma_planner.schema import ConfigFile


@dataclass(frozen=True)
class Physics:
    timestep: float            # [s]
    integrator: str            # euler | rk4 | implicit | implicitfast
    solver: str                # newton | cg | pgs
    iterations: int
    tolerance: float
    ls_iterations: int
    cone: str                  # elliptic | pyramidal
    impratio: float
    noslip_iterations: int
    noslip_tolerance: float
    gravity: list[float]       # [m/s^2] world frame

    def check(self) -> str:
        if self.timestep <= 0:
            return f"timestep must be > 0, got {self.timestep}"
        return "" if len(self.gravity) == 3 else "gravity needs 3 components"


@dataclass(frozen=True)
class Contact:
    solref: list[float]        # [time constant s, damping ratio]
    solimp: list[float]        # (dmin, dmax, width m, midpoint, power)
    condim: int
    margin: float              # [m]
    torsional_friction: float  # [m]
    rolling_friction: float    # [m]


@dataclass(frozen=True)
class Floor:
    size: list[float]          # [m] half sizes of the ground plane
    checker: list[float]       # rgb1, rgb2
    texrepeat: float           # checker repeats per metre
    reflectance: float


@dataclass(frozen=True)
class Meshes:
    max_faces: int             # per converted visual mesh
    visual: bool               # add the converted URDF meshes as visual geoms


@dataclass(frozen=True)
class Camera:
    distance: float            # [m]
    azimuth: float             # [deg]
    elevation: float           # [deg]
    lookat_offset: list[float]  # [m] added to the base position


@dataclass(frozen=True)
class Render:
    width: int                 # [px]
    height: int                # [px]
    shadows: bool
    shadow_size: int           # [px]
    shadow_clip: float
    reflections: bool
    skybox: bool
    fovy: float                # [deg]
    camera: Camera
    show_collision: bool
    show_sites: bool
    fps: float                 # MP4 default frame rate


@dataclass(frozen=True)
class SimSettings(ConfigFile):
    """config/sim.yaml."""

    FILE = "sim"

    physics: Physics
    contact: Contact
    floor: Floor
    meshes: Meshes
    render: Render


load_sim_settings = SimSettings.load


@dataclass(frozen=True)
class FacilitySettings(ConfigFile):
    """config/facility.yaml: the stations of the tasks and the props placed for them (poses [x m, y m, heading deg])."""

    FILE = "facility"

    stations: dict[str, list[float]]   # task -> where the robot stands to do it
    gate: list[float]                  # the ramp's low end and uphill heading
    bucket: list[float]                # the rope handle's stand

    def station(self, task: str) -> tuple[float, float, float]:
        """(x [m], y [m], yaw [rad]) where the robot stands to do `task`; ValueError if it has no station."""
        if task not in self.stations:
            raise ValueError(f"config/facility.yaml: no station for {task}")
        x, y, yaw = self.stations[task]
        return float(x), float(y), math.radians(yaw)

    def check(self) -> str:
        for name, pose in [*self.stations.items(), ("gate", self.gate), ("bucket", self.bucket)]:
            if len(pose) != 3:
                return f"{name}: a pose is [x, y, heading_deg], not {pose}"
        return ""
