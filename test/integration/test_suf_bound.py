"""The exact SUF's bound over every posture (roloma_planner/nlp/suf_bound.py; issue 14, item 2's question of
whether +15 % is reachable with the footholds fixed)."""
import numpy as np
import pytest

from roloma_planner.nlp.exact_suf import exact_suf_profile
from roloma_planner.nlp.suf_bound import posture_bound


@pytest.mark.parametrize("plan_fixture", ["wheel_25hz", "lever_25hz"])
def test_the_bound_is_above_the_exact_suf_and_below_plus_15_percent(robot, plan_fixture, request):
    """At every analysed mesh point the bound is at least the plan's exact SUF (it drops constraints: it must be
    an upper bound), and its mean is less than 15 % above the plan's: no posture with these footholds and
    end-effector points reaches +15 % (quasi-static)."""
    traj = request.getfixturevalue(plan_fixture)
    b = posture_bound(robot, traj, every=10)
    exact = exact_suf_profile(robot, traj).suf[b.knots]
    print(f"{plan_fixture}: bound mean {b.bound.mean():.1f} N, exact mean {exact.mean():.1f} N "
          f"(+{100 * (b.bound.mean() / exact.mean() - 1):.1f} % possible)")
    assert np.all(b.bound >= exact - 1e-6), (b.bound, exact)
    assert b.bound.mean() < 1.15 * exact.mean()


def test_at_the_plans_centre_of_mass_the_bound_is_the_exact_suf_without_torque_limits(robot, wheel_25hz):
    """The bound's set at the plan's own centre of mass is the exact SUF's with the torque limits lifted (the same
    six balance rows, written about the world origin instead of the base): their inradii agree; the bound, a
    maximum over the centre of mass, is at least that."""
    from roloma_planner.nlp import suf_bound

    lifted = exact_suf_profile(robot, wheel_25hz, tau_max=np.full(robot.nj, 1e6)).suf
    b = suf_bound.posture_bound(robot, wheel_25hz, every=25)
    for i, k in enumerate(b.knots):
        feet_p, ee_p, A_feet, force, moment, _ = suf_bound.plan_wrench(robot, wheel_25hz, int(k))
        at_plan = suf_bound._radius(feet_p, ee_p, A_feet, force, moment)
        assert at_plan == pytest.approx(lifted[k], rel=1e-5, abs=1e-6), (k, at_plan, lifted[k])
        assert b.bound[i] >= at_plan - 1e-6
