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


def _result(success, traj, solve_s=1.0, iterations=10):
    return SimpleNamespace(success=success, trajectory=traj, solve_time_s=solve_s, iterations=iterations, stats={},
                           status="ok" if success else "Infeasible_Problem_Detected")


def _plan(name):
    return SimpleNamespace(name=name, meta={"nlp3": {}, "solver": {}})


def _fake_analyses(monkeypatch, profiles: dict) -> None:
    """exact_suf_profile returns `profiles[plan name]` [N] as the plan's exact SUF."""
    from roloma_planner.nlp import exact_suf

    monkeypatch.setattr(exact_suf, "exact_suf_profile",
                        lambda robot, traj, frame=None, keep_facets=False: SimpleNamespace(
                            suf=np.array(profiles[traj.name])))


def _robust_problem():
    """The fields of an NLP 3 problem `_exact_floor` reads: the robot's sizes, a fixed start, no cuts yet."""
    robot = SimpleNamespace(nq=25, nv=24, nj=18, foot_frames=("LF", "RF", "LH", "RH"), n_base=6)
    return SimpleNamespace(robot=robot, start="fixed", exact_cuts=[])


def test_exact_floor_cuts_the_fixed_start_at_the_baseline_and_retries_a_failed_resolve_without_the_margin(
        monkeypatch):
    """The cut at mesh point 0 of a fixed start never asks more than the baseline's exact SUF; the other cuts ask the
    margin more, and a re-solve that fails with them is tried again with every cut at the baseline's value."""
    base_plan, first_plan, failed_plan, resolved_plan = (_plan(n) for n in ("base", "first", "failed", "resolved"))
    profiles = {"base": [10.0, 10.0, 10.0], "first": [9.0, 9.5, 10.5], "resolved": [10.0, 10.1, 10.5]}
    _fake_analyses(monkeypatch, profiles)
    asked = []

    def resolve(rob_pb, res, cuts, old, dips, ex, force, *rest):
        asked.append((dips.tolist(), np.array(force)))
        ok = len(asked) > 1
        return _result(ok, resolved_plan if ok else failed_plan), SimpleNamespace(exact_cuts=[("cut", k) for k in dips])

    monkeypatch.setattr(planner, "_resolve_with_cuts", resolve)
    out = planner._exact_floor(_robust_problem(), base_plan, _result(True, first_plan), 3, "ee", None, None, None)
    assert out.trajectory is resolved_plan
    (dips1, with_margin), (dips2, without) = asked
    assert dips1 == dips2 == [0, 1]
    assert with_margin[0] == 10.0 and math.isclose(with_margin[1], 10.0 * (1.0 + planner.EXACT_CUT_MARGIN))
    assert np.array_equal(without, profiles["base"])
    floor = out.stats["exact_floor"]
    assert floor["failed_resolves"] == 1 and floor["rounds"] == 1 and floor["points_below"] == 0
    assert out.iterations == 30 and out.solve_time_s == 3.0       # the first solve and both re-solves


def test_exact_floor_with_no_rounds_measures_the_plan_against_the_baseline_and_keeps_it(monkeypatch):
    """Rounds 0 (online plans' default): no re-solve, but the plan's exact SUF is measured against the baseline's, so
    the result says how many mesh points are below it and by how much, and carries both profiles."""
    base_plan, first_plan = _plan("base"), _plan("first")
    profiles = {"base": [10.0, 10.0, 10.0], "first": [9.0, 10.4, 11.0]}
    _fake_analyses(monkeypatch, profiles)

    def resolve(*args):
        raise AssertionError("no re-solve with 0 rounds")

    monkeypatch.setattr(planner, "_resolve_with_cuts", resolve)
    out = planner._exact_floor(_robust_problem(), base_plan, _result(True, first_plan), 0, "ee", None, None, None)
    assert out.trajectory is first_plan and out.iterations == 10
    floor = out.stats["exact_floor"]
    assert floor["rounds"] == 0 and floor["rounds_allowed"] == 0 and floor["points_below"] == 1
    assert math.isclose(floor["margin_after_n"], -1.0)
    assert math.isclose(floor["baseline_mean_n"], 10.0) and math.isclose(floor["plan_mean_n"], 30.4 / 3)
    assert first_plan.meta["nlp3"]["suf_exact"] == profiles["first"]
    assert first_plan.meta["nlp3"]["baseline_suf_exact"] == profiles["base"]


def test_plan_exact_suf_reuses_the_planners_measurement_only_at_the_end_effector_and_the_plans_mesh(monkeypatch):
    _fake_analyses(monkeypatch, {"plan": [5.0, 6.0, 7.0]})
    robot = SimpleNamespace(ee_frame="ee")

    def traj(frame, carried):
        return SimpleNamespace(name="plan", t=np.zeros(3), meta={"nlp3": {"frame": frame, "suf_exact": carried}})

    assert planner.plan_exact_suf(robot, traj("ee", [1.0, 2.0, 3.0])).tolist() == [1.0, 2.0, 3.0]    # carried
    assert planner.plan_exact_suf(robot, traj("base", [1.0, 2.0, 3.0])).tolist() == [5.0, 6.0, 7.0]  # other frame
    assert planner.plan_exact_suf(robot, traj("ee", [1.0, 2.0])).tolist() == [5.0, 6.0, 7.0]         # other mesh
    baseline = SimpleNamespace(name="plan", t=np.zeros(3), meta={})
    assert planner.plan_exact_suf(robot, baseline).tolist() == [5.0, 6.0, 7.0]
