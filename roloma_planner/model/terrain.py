"""The terrain the robot stands and walks on, as the planner sees it: the ground z = 0 and planar patches on it.

Surfaces are the *foot centres'* surfaces (the planner's point feet; the simulator builds each contact surface the
foot radius below along its normal, `roloma_sim.scene`). A `Patch` is a planar rectangle (a ramp's face, a landing's
top): centre [m, world], rotation (columns: along its length, across it, its upward normal) and half sizes [m].
`Terrain.surface(x, y)` is the highest patch over (x, y), or the ground; `Terrain.under_feet(feet)` the heights and
normals at the feet, which the planner uses for the footholds and the friction pyramids, and the teleop gait for
its footholds. JSON round trip (`to_json` / `from_json`) for the running system (`/roloma/terrain`).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Patch:
    """A walkable planar rectangle: centre (3,) [m, world], rotation (3x3: x along, y across, z normal), half sizes
    (along, across) [m]."""

    name: str
    centre: np.ndarray
    rotation: np.ndarray
    half_size: tuple[float, float]

    def __post_init__(self) -> None:
        R = np.asarray(self.rotation, dtype=float).reshape(3, 3)
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or R[2, 2] <= 0.1:
            raise ValueError(f"terrain patch '{self.name}': rotation must be a rotation with its normal upwards")
        object.__setattr__(self, "centre", np.asarray(self.centre, dtype=float).reshape(3))
        object.__setattr__(self, "rotation", R)

    @property
    def normal(self) -> np.ndarray:
        return self.rotation[:, 2].copy()

    def height(self, x, y):
        """[m] the patch's plane's height over (x, y) [m, world] (inside or not); floats, or arrays of one shape."""
        n, c = self.rotation[:, 2], self.centre
        z = c[2] - (n[0] * np.subtract(x, c[0]) + n[1] * np.subtract(y, c[1])) / n[2]
        return float(z) if np.ndim(z) == 0 else z

    def contains(self, x, y, margin: float = 1e-9):
        """Whether (x, y) lies over the rectangle (its point on the plane within the half sizes + margin [m]);
        floats, or arrays of one shape (then a boolean array)."""
        inside = self._over(x, y, self.height(x, y), margin)
        return bool(inside) if np.ndim(inside) == 0 else inside

    def _over(self, x, y, z, margin: float):
        """Whether the plane's points (x, y, z) [m, world] (z = `height(x, y)`) lie within the half sizes + margin."""
        c, R = self.centre, self.rotation
        px, py, pz = np.subtract(x, c[0]), np.subtract(y, c[1]), np.subtract(z, c[2])
        u = R[0, 0] * px + R[1, 0] * py + R[2, 0] * pz
        v = R[0, 1] * px + R[1, 1] * py + R[2, 1] * pz
        return (np.abs(u) <= self.half_size[0] + margin) & (np.abs(v) <= self.half_size[1] + margin)

    def to_dict(self) -> dict:
        return {"name": self.name, "centre": self.centre.tolist(), "rotation": self.rotation.tolist(),
                "half_size": [float(self.half_size[0]), float(self.half_size[1])]}


@dataclass(frozen=True)
class Terrain:
    """The ground (z = `ground_height` [m]) and the patches on it."""

    patches: tuple[Patch, ...] = field(default_factory=tuple)
    ground_height: float = 0.0

    @classmethod
    def flat(cls) -> "Terrain":
        return cls()

    @property
    def is_flat(self) -> bool:
        return not self.patches

    def surface(self, x: float, y: float) -> tuple[float, np.ndarray]:
        """(height [m], unit normal [world]) of the highest surface over (x, y)."""
        z, n = self.under_feet(np.array([[x, y]], dtype=float))
        return float(z[0]), n[0]

    def under_feet(self, feet: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Heights (n,) [m] and normals (n, 3) [world] of the highest surface under the feet (n, 2 or 3) [m, world]:
        each patch over the foot if it is higher than the ground and the patches before it."""
        xy = np.asarray(feet, dtype=float).reshape(-1, np.shape(feet)[-1])
        x, y = xy[:, 0], xy[:, 1]
        best = np.full(len(xy), float(self.ground_height))
        normals = np.tile(UP, (len(xy), 1))
        for p in self.patches:
            z = p.height(x, y)
            higher = p._over(x, y, z, 1e-9) & (z > best)
            best[higher] = z[higher]
            normals[higher] = p.rotation[:, 2]
        return best, normals

    def to_json(self) -> str:
        return json.dumps({"ground_height": self.ground_height, "patches": [p.to_dict() for p in self.patches]})

    @classmethod
    def from_json(cls, text: str) -> "Terrain":
        """The terrain of `to_json`'s text; ValueError naming what is wrong."""
        try:
            d = json.loads(text)
            if not isinstance(d, dict):
                raise TypeError(f"expected a JSON object, not {type(d).__name__}")
            patches = tuple(Patch(str(p["name"]), np.asarray(p["centre"], dtype=float),
                                  np.asarray(p["rotation"], dtype=float), (float(p["half_size"][0]),
                                                                            float(p["half_size"][1])))
                            for p in d.get("patches", []))
            ground = float(d.get("ground_height", 0.0))
        except (ValueError, KeyError, TypeError, IndexError) as e:
            raise ValueError(f"terrain: {type(e).__name__}: {e}") from None
        if not np.isfinite(ground) or any(not np.all(np.isfinite(p.centre)) for p in patches):
            raise ValueError("terrain: heights and centres must be finite")
        return cls(patches, ground)


def stance_error(terrain: Terrain, feet: np.ndarray) -> tuple[int, float]:
    """The foot farthest from the surface under it and its signed height above it [m] (feet (n, 3), world)."""
    z, _ = terrain.under_feet(feet)
    d = np.asarray(feet, dtype=float)[:, 2] - z
    i = int(np.argmax(np.abs(d)))
    return i, float(d[i])
