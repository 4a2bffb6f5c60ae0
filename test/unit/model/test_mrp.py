"""MRP maps, rates and x_q conversions against Pinocchio (quaternions, rotation matrices, integrate)."""
import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from roloma_planner.model import mrp


def _random_quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


def _axis_angle(axis, angle):
    axis = np.asarray(axis, dtype=float)
    return pin.exp3(axis / np.linalg.norm(axis) * angle)


def _ff_model():
    m = pin.Model()
    m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root")
    return m


@pytest.fixture
def rng():
    return np.random.default_rng(1234)


def test_quat_mrp_rotation_matches_pinocchio(rng):
    for _ in range(200):
        q = _random_quat(rng)
        R_ref = pin.Quaternion(q).toRotationMatrix()          # coeffs (x, y, z, w)
        s = mrp.quat_to_mrp(q)
        assert np.linalg.norm(s) <= 1.0 + 1e-15
        np.testing.assert_allclose(mrp.mrp_to_rot(s), R_ref, atol=1e-14)
        np.testing.assert_allclose(mrp.rot_to_mrp(R_ref), s, atol=1e-13)
        q2 = mrp.mrp_to_quat(s)
        assert q2[3] >= 0.0
        np.testing.assert_allclose(q2, q if q[3] >= 0 else -q, atol=1e-14)
        # -q is the same rotation and gives the same canonical MRP
        np.testing.assert_allclose(mrp.quat_to_mrp(-q), s, atol=1e-15)


@pytest.mark.parametrize("deg", [90.0, 170.0, 179.0, 179.9, 179.999999, 180.0])
def test_rot_to_mrp_near_180(rng, deg):
    axes = [rng.normal(size=3) for _ in range(20)] + [np.eye(3)[i] for i in range(3)] + [[1, 1, 0], [0, -1, 1]]
    for axis in axes:
        R = _axis_angle(axis, np.deg2rad(deg))
        s = mrp.rot_to_mrp(R)
        assert np.linalg.norm(s) <= 1.0 + 1e-12
        np.testing.assert_allclose(np.linalg.norm(s), np.tan(np.deg2rad(deg) / 4), atol=1e-9)
        np.testing.assert_allclose(mrp.mrp_to_rot(s), R, atol=1e-13)
        sh = mrp.mrp_shadow(s)
        np.testing.assert_allclose(mrp.mrp_to_rot(sh), R, atol=1e-13)
        c = mrp.mrp_canonical(sh)
        assert np.linalg.norm(c) <= 1.0 + 1e-12
        np.testing.assert_allclose(mrp.mrp_to_rot(c), R, atol=1e-13)
        if np.linalg.norm(sh) > 1.0 + 1e-9:          # at 180° (|σ| = 1) both representatives are canonical
            np.testing.assert_allclose(c, s, atol=1e-13)


def test_exact_180_rotation_matrices():
    for R in (np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0]),
              _axis_angle([1, 2, 3], np.pi)):
        s = mrp.rot_to_mrp(R)
        np.testing.assert_allclose(np.linalg.norm(s), 1.0, atol=1e-12)
        np.testing.assert_allclose(mrp.mrp_to_rot(s), R, atol=1e-13)
        np.testing.assert_allclose(mrp.mrp_shadow(s), -s, atol=1e-12)   # at 180° the shadow is −σ
        np.testing.assert_allclose(mrp.mrp_to_rot(mrp.mrp_canonical(s)), R, atol=1e-13)


def test_shadow_and_canonical(rng):
    for _ in range(100):
        s = rng.normal(size=3) * rng.uniform(0.01, 3.0)
        R = mrp.mrp_to_rot(s)
        sh = mrp.mrp_shadow(s)
        np.testing.assert_allclose(mrp.mrp_to_rot(sh), R, atol=1e-13)
        np.testing.assert_allclose(mrp.mrp_shadow(sh), s, rtol=1e-13)
        c = mrp.mrp_canonical(s)
        assert np.linalg.norm(c) <= 1.0
        np.testing.assert_allclose(mrp.mrp_to_rot(c), R, atol=1e-13)
        np.testing.assert_allclose(mrp.rot_to_mrp(R), c, atol=1e-12)
    with pytest.raises(ValueError):
        mrp.mrp_shadow(np.zeros(3))


def test_singular_only_at_360():
    axis = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
    for deg in (300.0, 350.0, 359.0, 359.99):
        s = axis * np.tan(np.deg2rad(deg) / 4)                 # non-canonical, large |σ|
        R = mrp.mrp_to_rot(s)
        assert np.all(np.isfinite(R))
        np.testing.assert_allclose(R, _axis_angle(axis, np.deg2rad(deg)), atol=1e-9)
        assert np.linalg.norm(mrp.mrp_canonical(s)) < 1.0


def test_mrp_rate_against_pin_integrate(rng):
    model = _ff_model()
    eps = 1e-6
    for _ in range(50):
        q = np.zeros(7)
        R0 = _axis_angle(rng.normal(size=3), rng.uniform(0.0, np.deg2rad(170)))
        q[3:7] = pin.Quaternion(R0).coeffs()
        v = rng.normal(size=6)

        def sigma_at(t):
            qt = pin.integrate(model, q, v * t)
            return mrp.quat_to_mrp(qt[3:7])

        fd = (sigma_at(eps) - sigma_at(-eps)) / (2 * eps)
        s0 = mrp.quat_to_mrp(q[3:7])
        rate = mrp.mrp_rate(s0, v[3:6])
        np.testing.assert_allclose(rate, fd, atol=1e-8)
        np.testing.assert_allclose(mrp.mrp_rate_matrix(s0) @ v[3:6], rate, atol=1e-15)


def test_pin_q_xq_round_trip(rng):
    for _ in range(50):
        q = np.concatenate([rng.normal(size=3), _random_quat(rng), rng.normal(size=18)])
        x = mrp.pin_q_to_xq(q)
        assert x.shape == (24,)
        q2 = mrp.xq_to_pin_q(x)
        assert q2.shape == (25,)
        sign = 1.0 if q[6] >= 0 else -1.0
        np.testing.assert_allclose(q2[3:7], sign * q[3:7], atol=1e-14)
        np.testing.assert_allclose(q2[[0, 1, 2] + list(range(7, 25))], q[[0, 1, 2] + list(range(7, 25))])
        np.testing.assert_allclose(mrp.pin_q_to_xq(q2), x, atol=1e-14)
        s = x[3:6]
        np.testing.assert_allclose(mrp.rot_to_mrp(mrp.mrp_to_rot(s)), s, atol=1e-13)


def test_integrate_exact_matches_pin_integrate_and_euler_is_first_order(rng):
    model = _ff_model()
    for _ in range(30):
        q = np.concatenate([rng.normal(size=3), _random_quat(rng)])
        v = rng.normal(size=6)
        h = 0.05
        x = np.concatenate([mrp.pin_q_to_xq(q), np.zeros(0)])
        ref = mrp.pin_q_to_xq(pin.integrate(model, q, v * h))
        ex = mrp.integrate_xq_exact(x, v, h)
        np.testing.assert_allclose(ex[:3], ref[:3], atol=1e-13)
        np.testing.assert_allclose(mrp.mrp_to_rot(ex[3:6]), mrp.mrp_to_rot(ref[3:6]), atol=1e-13)
        # Euler step: error O(h²); velocity (x' − x)/h = [R v_lin, σ̇]
        eu = mrp.integrate_xq(x, v, h)
        R = mrp.mrp_to_rot(x[3:6])
        np.testing.assert_allclose((eu[:3] - x[:3]) / h, R @ v[:3], atol=1e-13)
        np.testing.assert_allclose((eu[3:6] - x[3:6]) / h, mrp.mrp_rate(x[3:6], v[3:6]), atol=1e-13)
        assert np.abs(mrp.mrp_to_rot(eu[3:6]) - mrp.mrp_to_rot(ref[3:6])).max() < 10 * h**2 * (1 + v @ v)


def test_casadi_matches_numpy(rng):
    sx_s, sx_w = ca.SX.sym("s", 3), ca.SX.sym("w", 3)
    mx_s, mx_w = ca.MX.sym("s", 3), ca.MX.sym("w", 3)
    xq, vv, h = ca.SX.sym("x", 24), ca.SX.sym("v", 24), ca.SX.sym("h")
    f_sx = ca.Function("f", [sx_s, sx_w], [mrp.mrp_to_rot(sx_s), mrp.mrp_rate(sx_s, sx_w), mrp.mrp_shadow(sx_s),
                                           mrp.mrp_rate_matrix(sx_s), mrp.mrp_canonical(sx_s), mrp.skew(sx_w)])
    f_mx = ca.Function("g", [mx_s, mx_w], [mrp.mrp_to_rot(mx_s), mrp.mrp_rate(mx_s, mx_w), mrp.mrp_shadow(mx_s),
                                           mrp.mrp_rate_matrix(mx_s), mrp.mrp_canonical(mx_s), mrp.skew(mx_w)])
    f_int = ca.Function("i", [xq, vv, h], [mrp.integrate_xq(xq, vv, h)])
    for _ in range(30):
        s = rng.normal(size=3) * rng.uniform(0.1, 2.0)
        w = rng.normal(size=3)
        ref = [mrp.mrp_to_rot(s), mrp.mrp_rate(s, w), mrp.mrp_shadow(s), mrp.mrp_rate_matrix(s),
               mrp.mrp_canonical(s), mrp.skew(w)]
        dm = [mrp.mrp_to_rot(ca.DM(s)), mrp.mrp_rate(ca.DM(s), ca.DM(w))]
        for out in (f_sx(s, w), f_mx(s, w)):
            for a, b in zip(out, ref):
                np.testing.assert_allclose(np.array(a).reshape(b.shape), b, atol=1e-15, rtol=1e-15)
        for a, b in zip(dm, ref):
            np.testing.assert_allclose(np.array(a).reshape(b.shape), b, atol=1e-15, rtol=1e-15)
        x = rng.normal(size=24)
        v = rng.normal(size=24)
        np.testing.assert_allclose(np.array(f_int(x, v, 0.02)).ravel(), mrp.integrate_xq(x, v, 0.02), atol=1e-15)
