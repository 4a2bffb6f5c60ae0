"""roloma_planner/planner.py's pieces that need no solve (the solves are in test/integration/test_exact_robust.py)."""
import math
from types import SimpleNamespace

import numpy as np

from roloma_planner import planner


def _analysis(worst, normals, dist):
    return SimpleNamespace(direction={3: np.asarray(worst, dtype=float)},
                           facets={3: (np.asarray(normals, dtype=float), np.asarray(dist, dtype=float))})


def test_cut_directions_worst_first_then_nearer_facets_spread_and_capped():
    c, s = math.cos(0.05), math.sin(0.05)
    worst = [0.0, 1.0, 0.0]
    normals = [worst, [s, c, 0.0],           # the worst facet, and one 0.05 rad from it: too close to add
               [0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [-1.0, 0.0, 0.0]]
    dist = [50.0, 50.5, 51.0, 52.0, 53.0, 54.0]
    dirs = planner._cut_directions(_analysis(worst, normals, dist), 3, 60.0)
    assert len(dirs) == planner.EXACT_CUT_DIRECTIONS == 4
    assert np.allclose(dirs, [worst, [0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    # only facets nearer than the cut's force: a plan that resists the force there needs no cut
    assert np.allclose(planner._cut_directions(_analysis(worst, normals, dist), 3, 51.5), [worst, [0.0, -1.0, 0.0]])


def test_cut_directions_without_facets_is_the_worst_direction():
    ex = SimpleNamespace(direction={3: np.array([0.0, 0.0, 1.0])}, facets={})
    assert np.allclose(planner._cut_directions(ex, 3, 10.0), [[0.0, 0.0, 1.0]])
