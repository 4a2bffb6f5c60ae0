"""Prescribed contact sequences: which foot is in stance on which interval, and where.

Time grid: N equal intervals of length h between M = N + 1 mesh points (knots) 0..N.
Contact forces live on intervals (λ_k, k = 0..N-1, like τ_k). A foot in stance on interval k is
still at its foothold at knots k and k+1, so a knot is in stance if an adjacent interval is.
Footholds, normals and friction coefficients are per stance phase (a maximal run of stance
intervals of one foot), so inclined ground works.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class StancePhase:
    """Foot `foot` (index into the robot's legs) stands at `foothold` [m, world] on intervals
    start..end-1, on ground with unit `normal` (world) and friction coefficient `mu`."""

    foot: int
    start: int
    end: int
    foothold: np.ndarray
    normal: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    mu: float = 0.7

    def __post_init__(self) -> None:
        self.foothold = np.asarray(self.foothold, dtype=float).reshape(3)
        n = np.asarray(self.normal, dtype=float).reshape(3)
        self.normal = n / np.linalg.norm(n)


@dataclass
class ContactSchedule:
    """Stance phases of every foot over `n_intervals` intervals."""

    n_intervals: int
    n_feet: int
    phases: list[StancePhase]

    @classmethod
    def all_stance(cls, n_intervals: int, footholds: np.ndarray, mu: float,
                   normals: np.ndarray | None = None) -> "ContactSchedule":
        """Every foot in stance for the whole motion at `footholds` (n_feet, 3)."""
        footholds = np.asarray(footholds, dtype=float)
        nf = footholds.shape[0]
        normals = np.tile([0.0, 0.0, 1.0], (nf, 1)) if normals is None else np.asarray(normals, float)
        return cls(n_intervals, nf, [StancePhase(f, 0, n_intervals, footholds[f], normals[f], mu)
                                     for f in range(nf)])

    def with_swing(self, foot: int, start: int, end: int, new_foothold: np.ndarray | None = None,
                   new_normal: np.ndarray | None = None) -> "ContactSchedule":
        """A copy where `foot` swings on intervals start..end-1 and then lands at `new_foothold` on a surface of
        normal `new_normal` (defaults: where it took off, the same surface). Raises ValueError if the foot is not in
        stance there."""
        if not 0 < start < end < self.n_intervals:
            raise ValueError(f"swing [{start}, {end}) must lie strictly inside 0..{self.n_intervals}")
        phases = []
        done = False
        for p in self.phases:
            if p.foot == foot and p.start < start and end < p.end and not done:
                phases.append(StancePhase(foot, p.start, start, p.foothold, p.normal, p.mu))
                land = p.foothold if new_foothold is None else new_foothold
                phases.append(StancePhase(foot, end, p.end, land, p.normal if new_normal is None else new_normal,
                                          p.mu))
                done = True
            else:
                phases.append(p)
        if not done:
            raise ValueError(f"foot {foot} is not in stance around intervals [{start}, {end})")
        return ContactSchedule(self.n_intervals, self.n_feet, phases)

    def stance(self) -> np.ndarray:
        """(N, n_feet) bool: foot in stance (force allowed) on interval k."""
        s = np.zeros((self.n_intervals, self.n_feet), dtype=bool)
        for p in self.phases:
            s[p.start:p.end, p.foot] = True
        return s

    def knot_phase(self) -> np.ndarray:
        """(M, n_feet) int: index of the stance phase holding the foot at knot k, or -1 (swing)."""
        idx = -np.ones((self.n_intervals + 1, self.n_feet), dtype=int)
        for i, p in enumerate(self.phases):
            idx[p.start:p.end + 1, p.foot] = i
        return idx

    def interval_phase(self) -> np.ndarray:
        """(N, n_feet) int: stance phase index per interval, or -1."""
        idx = -np.ones((self.n_intervals, self.n_feet), dtype=int)
        for i, p in enumerate(self.phases):
            idx[p.start:p.end, p.foot] = i
        return idx

    def validate(self) -> None:
        """Raises ValueError on overlapping phases or bad ranges."""
        cover = np.zeros((self.n_intervals, self.n_feet), dtype=int)
        for p in self.phases:
            if not (0 <= p.start < p.end <= self.n_intervals) or not 0 <= p.foot < self.n_feet:
                raise ValueError(f"bad stance phase {p}")
            cover[p.start:p.end, p.foot] += 1
        if cover.max() > 1:
            raise ValueError("stance phases of one foot overlap")
        if np.any(cover.sum(axis=1) == 0):
            raise ValueError("an interval has no foot in stance: the robot would be flying")


PYRAMID_ROWS = 5       # rows of `friction_pyramid`: four faces and the normal row
FACE_NAMES = ("face 0", "face 1", "face 2", "face 3", "normal")   # the rows' names, in that order


def friction_pyramid(normal: np.ndarray, mu: float) -> np.ndarray:
    """(5, 3) matrix A with A f <= 0 the four-sided inner pyramid of eq. 9–11 and -n·f <= 0.

    Rows: ±t·f - (μ/√2) n·f <= 0, ±b·f - (μ/√2) n·f <= 0, -n·f <= 0, with (t, b, n) a direct frame.
    """
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t = np.cross(helper, n)
    t /= np.linalg.norm(t)
    b = np.cross(n, t)
    c = mu / np.sqrt(2.0)
    return np.array([t - c * n, -t - c * n, b - c * n, -b - c * n, -n])
