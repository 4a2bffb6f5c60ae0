"""How the CasADi kernels are compared with Pinocchio: random states in both base conventions (Pinocchio's
quaternion q and the planner's MRP x_q), the relative error check, and contact forces for `pin.rnea`."""
import numpy as np
import pinocchio as pin

from roloma_planner.model.mrp import pin_q_to_xq

N_STATES = 25
TOL = 1e-9


def random_states(robot, n=N_STATES, seed=7):
    """Random (q, x_q, v, vdot, lam): random base orientation, joints, velocities, accelerations, forces."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        q = robot.random_configuration(rng, joint_spread=1.5)
        v = rng.normal(size=robot.nv) * 2.0
        a = rng.normal(size=robot.nv) * 5.0
        lam = rng.normal(size=3 * len(robot.foot_frames)) * 100.0
        out.append((q, pin_q_to_xq(q), v, a, lam))
    return out


def assert_close(a, b, tol=TOL, what="error"):
    """max |a − b| / max(1, |b|) (relative for large magnitudes)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    err = np.abs(a - b).max() / max(1.0, np.abs(b).max())
    assert err < tol, f"{what} {err:.3e} >= {tol}"
    return err


def fext_local(model, data, frames, lam):
    """World forces at frame origins -> pin.StdVec_Force in each parent joint's LOCAL frame."""
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for k, name in enumerate(frames):
        fr = model.frames[model.getFrameId(name)]
        f_loc = data.oMi[fr.parentJoint].rotation.T @ lam[3 * k:3 * k + 3]
        fext[fr.parentJoint] = fext[fr.parentJoint] + pin.Force(f_loc, np.cross(fr.placement.translation, f_loc))
    return fext
