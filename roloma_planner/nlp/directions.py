"""Force directions for the exact-robust NLP 3: the vertices of a polytope inscribed in the unit sphere.

If the robot resists the force r d_v at every vertex d_v (each with its own response), it resists every force of
the convex hull r P (a convex combination of the responses resists the combination of the forces: every
constraint is linear in (f, Δλ, Δτ) at a mesh point), and r P contains the ball of radius ρ_P r, where ρ_P is P's
inradius (`inscribed_ratio`). So ρ_P r is a certified lower bound of the exact SUF (`exact_suf`), and r an upper
one for a ball through the vertices. Sets (vertex count: inradius ratio):
6 octahedron 0.577, 12 icosahedron 0.795, 42 the icosahedron's first geodesic subdivision 0.934.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

SETS = (6, 12, 42)


def _icosahedron() -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    p = (1.0 + math.sqrt(5.0)) / 2.0
    v = np.array([[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
                  [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=float)
    from scipy.spatial import ConvexHull

    faces = [tuple(int(i) for i in s) for s in ConvexHull(v).simplices]
    return v / np.linalg.norm(v, axis=1, keepdims=True), faces


@lru_cache(maxsize=None)
def sphere_vertices(n: int) -> np.ndarray:
    """(n, 3) unit directions (world): the vertices of a polytope inscribed in the unit sphere, n in `SETS`."""
    if n == 6:
        return np.vstack([np.eye(3), -np.eye(3)])
    if n not in SETS:
        raise ValueError(f"vertices must be one of {', '.join(map(str, SETS))}, not {n}")
    v, faces = _icosahedron()
    if n == 12:
        return v
    points = list(v)
    mid: dict[tuple[int, int], int] = {}
    for face in faces:
        for a, b in ((face[0], face[1]), (face[1], face[2]), (face[2], face[0])):
            key = (min(a, b), max(a, b))
            if key not in mid:
                m = v[a] + v[b]
                mid[key] = len(points)
                points.append(m / np.linalg.norm(m))
    return np.array(points)


@lru_cache(maxsize=None)
def inscribed_ratio(n: int) -> float:
    """The inradius of the hull of `sphere_vertices(n)` (its circumradius is 1): the distance of its nearest
    facet from the origin."""
    from scipy.spatial import ConvexHull

    return float(np.min(-ConvexHull(sphere_vertices(n)).equations[:, 3]))
