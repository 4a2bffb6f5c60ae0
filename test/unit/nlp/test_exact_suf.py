"""The exact SUF (roloma_planner/nlp/exact_suf.py) on cases with a known answer: polytopes given by their
support LPs (an octahedron, a Minkowski sum of boxes through lifted variables, the origin outside), and a
standing robot whose weakest link is one arm joint's torque. The planned wheel is checked against a
brute-force direction sweep in test/integration/test_robustness_wheel.py."""
import math

import numpy as np
import pytest

from roloma_planner.nlp import exact_suf as E
from roloma_planner.nlp import robustness as R
from test.unit.nlp.test_robustness import _static, torque_bottleneck


def _octahedron(scale: float, centre=(0.0, 0.0, 0.0)) -> E.SupportLP:
    """{f : ±f_x ± f_y ± f_z <= scale} shifted by `centre`, as rows over f alone."""
    A = np.array([[a, b, c] for a in (1, -1) for b in (1, -1) for c in (1, -1)], dtype=float)
    hi = scale + A @ np.asarray(centre, dtype=float)
    return E.SupportLP(A, np.full(8, -np.inf), hi, np.full(3, -1e5), np.full(3, 1e5))


def test_octahedron_inradius_and_worst_direction():
    lp = _octahedron(2.0)
    r, n, _ = E.inradius(lp)
    assert r == pytest.approx(2.0 / math.sqrt(3), rel=1e-9)
    assert np.allclose(np.abs(n), 1 / math.sqrt(3), atol=1e-9)          # a facet normal (±1, ±1, ±1)/√3


def test_minkowski_sum_of_boxes_through_lifted_variables():
    """f = z + w, z in box a (column bounds), w = f - z in box b (rows): F = a + b, a box whose nearest face
    to the origin is at min over axes of (-lo, hi) of the sum."""
    lo_a, hi_a = np.array([-1.0, -2.0, -3.0]), np.array([1.5, 2.0, 0.5])
    lo_b, hi_b = np.array([-0.5, -0.1, -0.2]), np.array([0.25, 0.3, 0.1])
    A = np.hstack([-np.eye(3), np.eye(3)])                               # w = f - z
    col_lo = np.concatenate([lo_a, np.full(3, -1e5)])
    col_hi = np.concatenate([hi_a, np.full(3, 1e5)])
    r, n, _ = E.inradius(E.SupportLP(A, lo_b, hi_b, col_lo, col_hi))
    expected = min(np.min(-(lo_a + lo_b)), np.min(hi_a + hi_b))          # z: hi 0.5 + 0.1 = 0.6
    assert r == pytest.approx(expected, rel=1e-9) and expected == pytest.approx(0.6)
    assert np.allclose(n, [0.0, 0.0, 1.0], atol=1e-9)


def test_out_of_lps_gives_the_certified_lower_end():
    """A ball (support h(u) = 1, maximiser u) has no facets: the iteration cannot converge. Out of LPs, inradius
    returns the support points' hull's inradius (below the true 1, not far) and warns with the bracket."""
    def ball(u):
        u = np.asarray(u, dtype=float)
        return 1.0, u / np.linalg.norm(u)

    with pytest.warns(RuntimeWarning, match=r"certified bracket \[0\.9\d*, 1\] N"):
        r, n, _ = E.inradius(ball, max_lps=60)
    assert 0.9 < r < 1.0 and np.linalg.norm(n) == pytest.approx(1.0)


def test_origin_outside_gives_zero():
    r, _, _ = E.inradius(_octahedron(1.0, centre=(3.0, 0.0, 0.0)))
    assert r == 0.0


def test_torque_bottleneck_matches_hand_computation(robot):
    """Standing, generous leg torques and friction, a tight limit on the elbow: the forces the robot resists
    are the slab |J_e[:, j3]ᵀ f| <= margin of that joint (intersected with looser ones), so the exact SUF is
    margin / ‖J_e[:, j3]‖ too (as the paper's bound, `test_robustness`), binding the elbow's torque."""
    traj, tmax, j3, col, bounds, Je = torque_bottleneck(robot)
    res = E.exact_suf_profile(robot, traj, tau_max=tmax, mu=50.0)
    assert np.allclose(res.suf, min(bounds.values()), rtol=1e-6)
    assert all(b.startswith("torque j2s6s200_joint_3") for b in res.binding), res.binding
    u = Je[:, 6 + j3] / col[j3]                                          # the slab's normal
    assert np.allclose(np.abs(res.direction @ u), 1.0, atol=1e-6)


def test_never_below_the_papers_bound_and_zero_where_violated(robot):
    """The paper's SUF asks one linear response for every force: a lower bound of the exact value at every
    mesh point. A state that violates a torque limit resists nothing: 0, status 'violated' as the paper's."""
    traj = _static(robot, np.ones((3, 4), dtype=bool))
    tmax = robot.tau_max.copy()
    tmax[robot.joint_index("LF_KFE")] = 0.5 * abs(traj.tau[1, robot.joint_index("LF_KFE")])
    paper, exact = R.suf_profile(robot, traj), E.exact_suf_profile(robot, traj)
    assert np.all(exact.suf >= paper.suf - 1e-6) and np.all(exact.suf > 0)
    bad = E.exact_suf_profile(robot, traj, tau_max=tmax)
    assert np.all(bad.suf == 0.0) and set(bad.status) == {"violated"}


def test_analyze_json_is_the_only_output_on_stdout(robot, tmp_path):
    """`roloma analyze --json` in its own process: stdout is exactly one JSON object with the exact SUF
    (the LP solver's banner, printed by C++ to file descriptor 1, must not reach it)."""
    import json
    import subprocess
    import sys

    from test.conftest import REPO_ROOT

    path = _static(robot, np.ones((3, 4), dtype=bool)).save(tmp_path / "stand.npz")
    p = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "analyze", str(path), "--json", "--quiet"],
                       capture_output=True, text=True, timeout=120, cwd=REPO_ROOT)
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert len(data["suf_exact"]) == 4 and min(data["suf_exact"]) >= min(data["suf"]) - 1e-6


def test_near_coplanar_facets():
    """Many nearly parallel facets (a cap of 40 normals within 1e-3 rad of +z, offsets within 1e-9): the
    support points lie almost on one plane, where qhull's incremental merging can fail; the result is still
    the nearest facet's distance, min_i b_i / |a_i|."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        cap = np.column_stack([rng.normal(scale=1e-3, size=(40, 2)), np.ones(40)])
        A = np.vstack([np.eye(3), -np.eye(3), cap / np.linalg.norm(cap, axis=1)[:, None]])
        hi = np.concatenate([[1.0, 2.0, 3.0], [1.5, 2.5, 0.8], 0.79 + rng.normal(scale=1e-9, size=40)])
        r, _, _ = E.inradius(E.SupportLP(A, np.full(len(hi), -np.inf), hi, np.full(3, -1e5), np.full(3, 1e5)))
        assert r == pytest.approx(np.min(hi / np.linalg.norm(A, axis=1)), rel=1e-6)


def test_inradius_returns_the_hulls_facets_nearest_first():
    """The facets `inradius` hands back (for the exact cuts' directions): unit normals, nearest first, every distance
    at most the polytope's support in its normal (the hull lies inside), the nearest one the inradius itself."""
    lp = _octahedron(2.0, centre=(0.3, 0.0, 0.0))
    facets = []
    r, n, _ = E.inradius(lp, facets=facets)
    assert len(facets) == 1
    normals, dist = facets[0]
    assert normals.shape == (dist.size, 3) and dist.size >= 8
    assert np.allclose(np.linalg.norm(normals, axis=1), 1.0)
    assert np.all(np.diff(dist) >= 0.0) and dist[0] == pytest.approx(r, rel=1e-12)
    assert np.allclose(normals[0], n)
    for u, d in zip(normals, dist):
        assert d <= lp(u)[0] + 1e-9
