"""roloma_planner.trajectory: the file format round trip, 400 Hz resampling and holding the last knot."""
import numpy as np
import pytest

from roloma_planner.trajectory import Trajectory


def _traj(n=10, rate=20.0, nj=18, nf=4, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n + 1) / rate
    q = rng.normal(size=(n + 1, 7 + nj))
    q[:, 3:7] /= np.linalg.norm(q[:, 3:7], axis=1, keepdims=True)
    return Trajectory(t, q, rng.normal(size=(n + 1, 6 + nj)), rng.normal(size=(n, nj)), rng.normal(size=(n, nf, 3)),
                      rng.random((n, nf)) > 0.3, {"task": "x", "rate_hz": rate})


def test_round_trip_keeps_every_field(tmp_path):
    a = _traj()
    b = Trajectory.load(a.save(tmp_path / "a.npz"))
    for f in ("t", "q", "v", "tau", "lam", "stance"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert b.meta == a.meta
    with pytest.raises(ValueError, match="not a roloma trajectory"):
        np.savez(tmp_path / "x.npz", t=a.t)
        Trajectory.load(tmp_path / "x.npz")


def test_with_hold_appends_the_last_knot_at_rest():
    """`with_hold(s)`: whole intervals covering s seconds, the last configuration at zero velocity, the last
    interval's torques, forces and stance; the motion before it unchanged; 0 s is the trajectory itself."""
    a = _traj(n=10, rate=20.0, nj=5, nf=3)
    b = a.with_hold(0.12)                     # 2.4 intervals -> 3
    n = a.n_intervals
    assert b.n_intervals == n + 3 and b.duration == pytest.approx(a.duration + 0.15)
    assert b.h == pytest.approx(a.h) and np.allclose(np.diff(b.t), a.h)
    for f in ("q", "v"):
        np.testing.assert_array_equal(getattr(b, f)[:n + 1], getattr(a, f))
    for f in ("tau", "lam", "stance"):
        np.testing.assert_array_equal(getattr(b, f)[:n], getattr(a, f))
        np.testing.assert_array_equal(getattr(b, f)[n:], np.repeat(getattr(a, f)[-1:], 3, axis=0))
    np.testing.assert_array_equal(b.q[n + 1:], np.repeat(a.q[-1:], 3, axis=0))
    assert not b.v[n + 1:].any()
    assert b.meta["held_after_s"] == pytest.approx(0.15) and "held_after_s" not in a.meta
    assert a.with_hold(0.0) is a


def test_resample_interpolates_positions_and_holds_torques():
    a = _traj(n=4, rate=10.0)
    r = a.resample(400.0)
    assert r["t"].shape == (161,) and r["q"].shape == (161, 25)
    np.testing.assert_allclose(r["q_joints"][[0, 40, 160]], a.q[[0, 1, 4], 7:])
    np.testing.assert_allclose(r["q_joints"][20], 0.5 * (a.q[0, 7:] + a.q[1, 7:]))
    np.testing.assert_array_equal(r["tau"][:40], np.repeat(a.tau[:1], 40, axis=0))
    np.testing.assert_allclose(np.linalg.norm(r["q"][:, 3:7], axis=1), 1.0)
