"""config/library.yaml: the behaviour library's settings."""
from __future__ import annotations

from dataclasses import dataclass

from roloma_planner.schema import ConfigFile


@dataclass(frozen=True)
class PoseRanges:
    x_m: tuple[float, float]            # base x offset range [m]
    y_m: tuple[float, float]            # base y offset range [m]
    yaw_deg: tuple[float, float]        # base yaw offset range [deg]

    def check(self) -> str | None:
        for name in ("x_m", "y_m", "yaw_deg"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                return f"{name}: the range [{lo}, {hi}] is empty"
        return None


@dataclass(frozen=True)
class Serve:
    position_m: float                   # [m] prop position in the base frame, entry vs request
    yaw_deg: float                      # [deg] prop yaw in the base frame
    joints_rad: float                   # [rad] start joint angles, largest difference
    warm_start: bool                    # farther: warm-start NLP 3 from the nearest entry


@dataclass(frozen=True)
class LibrarySettings(ConfigFile):
    """config/library.yaml."""

    FILE = "library"

    poses: PoseRanges
    objective: str
    exact_floor_rounds: int             # robust builds (exact-robust NLP 3): re-solves with exact cuts, at most
    workers: int
    serve: Serve
    db: str | None = None
    rate_hz: float | None = None

    def plan_params(self, params: dict | None) -> dict:
        """The task parameters a library plan (built or served) uses: `params`, with `rate_hz` from this file
        unless they set one."""
        out = dict(params or {})
        if self.rate_hz is not None:
            out.setdefault("rate_hz", self.rate_hz)
        return out

    def check(self) -> str | None:
        if self.objective not in ("robust", "baseline"):
            return f"objective must be robust or baseline, got '{self.objective}'"
        if self.exact_floor_rounds < 0:
            return "exact_floor_rounds must be >= 0"
        if self.workers < 1:
            return "workers must be >= 1"
        return None


load_library_settings = LibrarySettings.load
