"""roloma_planner.nlp.transcription: the exact-cut kernel (a given force resisted by a response of its own) against
the independent LP of `oracles` at a standing pose, and the warm start's primal-dual point."""
import numpy as np
import pytest

from roloma_planner.model import mrp
from roloma_planner.model.contacts import friction_pyramid
from roloma_planner.model.statics import static_torques_forces
from roloma_planner.nlp.layout import Layout
from roloma_planner.nlp.oracles import direction_sweep_response
from roloma_planner.nlp.transcription import Kernels


@pytest.fixture(scope="module")
def standing(robot):
    q = robot.q_standing.copy()
    tau, lam = static_torques_forces(robot, q, np.ones((1, 4), bool))
    return q, tau[0], lam[0]


def _cut_rows(robot, kernels, q, tau, lam, dlam, force, mu):
    L = Layout.of(robot)
    z = np.concatenate([mrp.pin_q_to_xq(q), tau / kernels.tau_scale, lam.ravel() / kernels.lam_scale,
                        dlam.ravel() / kernels.lam_scale])
    assert z.size == L.n_cut_in
    A = np.concatenate([friction_pyramid(np.array([0.0, 0.0, 1.0]), mu).ravel() for _ in range(L.n_feet)])
    g = np.asarray(kernels.cut(robot.ee_frame)[0](z, np.concatenate([A, force]))).ravel()
    nb, nfr = L.n_base, L.n_feet * 5
    return g[:nb], g[nb:nb + nfr], g[nb + nfr:]


@pytest.mark.parametrize("direction", [(1.0, 0.0, 0.0), (0.2, -0.6, -0.77)])
def test_cut_rows_hold_for_the_lps_response_and_not_beyond(robot, standing, direction):
    """The LP's largest force along d with its response meets the cut's rows (base rows 0, pyramids <= 0, torques in
    [-1, 1]); the same force without a response breaks the base rows, and 1.05 x the force with the response
    scaled breaks a pyramid or torque row (the LP's force is the largest)."""
    q, tau, lam = standing
    mu = robot.mu
    K = Kernels(robot, robot.ee_frame, compile=False)
    d = np.asarray(direction) / np.linalg.norm(direction)
    normals = np.tile([0.0, 0.0, 1.0], (4, 1))
    alpha, dlam = direction_sweep_response(robot, q, tau, lam, np.ones(4, bool), robot.ee_frame, d, normals,
                                           np.full(4, mu))
    assert alpha > 10.0
    base, fric, torq = _cut_rows(robot, K, q, tau, lam, dlam, alpha * d, mu)
    assert np.abs(base).max() < 1e-9 and fric.max() < 1e-9 and np.abs(torq).max() < 1 + 1e-9
    base, _, _ = _cut_rows(robot, K, q, tau, lam, np.zeros_like(dlam), alpha * d, mu)
    assert np.abs(base).max() > 1e-3
    base, fric, torq = _cut_rows(robot, K, q, tau, lam, 1.05 * dlam, 1.05 * alpha * d, mu)
    assert np.abs(base).max() < 1e-9
    assert fric.max() > 1e-6 or np.abs(torq).max() > 1 + 1e-6


def test_nlp3_barrier_start_scales_with_the_mesh():
    """NLP 3's configured mu_init holds for `nlp3.mu_init_intervals` intervals and scales by that / N (its objective is
    a mean over the mesh, the barrier a sum); a mu_init set by the caller is kept as given, and NLP 1 is untouched."""
    from roloma_planner.nlp.solver_settings import load_solver_settings
    from roloma_planner.nlp.transcription import solver_options

    cfg = load_solver_settings()
    mu, ref = float(cfg.nlp3.ipopt["mu_init"]), cfg.nlp3.mu_init_intervals
    assert solver_options("ipopt", None, "nlp3", ref)["mu_init"] == pytest.approx(mu)
    assert solver_options("ipopt", None, "nlp3", 4 * ref)["mu_init"] == pytest.approx(mu / 4)
    assert solver_options("ipopt", {"mu_init": 3e-6}, "nlp3", 4 * ref)["mu_init"] == 3e-6
    assert solver_options("ipopt", None, "nlp1", 4 * ref) == solver_options("ipopt", None, "nlp1")
