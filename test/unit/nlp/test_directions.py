"""The inscribed polytopes of the exact-robust NLP 3 (`nlp.directions`), checked against their closed forms."""
import math

import numpy as np
import pytest

from roloma_planner.nlp.directions import SETS, inscribed_ratio, sphere_vertices

# inradius / circumradius: octahedron 1/sqrt(3); icosahedron sqrt((5 + 2 sqrt 5) / 15) (its faces' distance)
CLOSED_FORM = {6: 1.0 / math.sqrt(3.0), 12: math.sqrt((5.0 + 2.0 * math.sqrt(5.0)) / 15.0)}


@pytest.mark.parametrize("n", SETS)
def test_unit_distinct_and_centrally_symmetric(n):
    d = sphere_vertices(n)
    assert d.shape == (n, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    gaps = np.linalg.norm(d[:, None] - d[None], axis=-1) + 10 * np.eye(n)
    assert gaps.min() > 0.3                                            # no vertex twice
    assert all(np.min(np.linalg.norm(d + v, axis=1)) < 1e-12 for v in d)   # -v is a vertex too


@pytest.mark.parametrize("n", sorted(CLOSED_FORM))
def test_inscribed_ratio_closed_form(n):
    assert inscribed_ratio(n) == pytest.approx(CLOSED_FORM[n], abs=1e-12)


def test_more_vertices_inscribe_a_larger_ball():
    ratios = [inscribed_ratio(n) for n in SETS]
    assert ratios == sorted(ratios) and 0.93 < ratios[-1] < 1.0


def test_ball_inside_the_hull_sampled():
    """Every point of the ball of radius ratio lies in the hull (sampled on its sphere): the certificate."""
    from scipy.spatial import ConvexHull

    rng = np.random.default_rng(0)
    for n in SETS:
        eq = ConvexHull(sphere_vertices(n)).equations
        u = rng.normal(size=(2000, 3))
        u *= inscribed_ratio(n) / np.linalg.norm(u, axis=1, keepdims=True)
        assert np.max(u @ eq[:, :3].T + eq[:, 3]) <= 1e-12


def test_unknown_set_refused():
    with pytest.raises(ValueError, match="vertices must be one of"):
        sphere_vertices(7)
