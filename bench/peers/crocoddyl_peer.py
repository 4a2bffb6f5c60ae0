"""The peer a user would pick instead: a roloma task written for Crocoddyl and solved with mim-solvers' CSQP.

Runs in the peer's own venv (.venv/peers: pinocchio 4.0.0, crocoddyl 3.2.1, mim-solvers 0.3.0; see
requirements-peers.txt) and imports nothing of roloma. `roloma bench peers` (bench/bench_peers.py) writes the problem
as JSON, runs `.venv/peers/bin/python crocoddyl_peer.py SPEC.json OUT.npz` and judges the result with roloma's own
checks. The problem is the one NLP 1 solves, as far as Crocoddyl's model classes express it:
- contact dynamics (DifferentialActionModelContactFwdDynamics) with the four point feet as 3-D contacts in the world
  frame (LOCAL_WORLD_ALIGNED), semi-implicit Euler (IntegratedActionModelEuler: v' = v + a h, q' = q ⊕ v' h, as ours);
- objective: h Σ |τ/τ_max|² + |λ/(m g)|², NLP 1's baseline weights, plus (state_weight > 0) a small regularisation
  of the state towards the start that Crocoddyl's problems need (NLP 1 has none);
- constraints (CSQP): the end-effector position at the task's knots (equalities, or within pos_tol), the friction
  pyramids (4 faces at μ/√2, as ours, and the unilateral row), the torque limits, the joint position limits, v = 0 at
  the end. Not expressed: the end effector's axis constraints (Crocoddyl has no axis-alignment residual; a full
  rotation residual would over-constrain the roll), NLP 1's velocity limits and the base height box. The checks
  report the axis error of the result.
Output npz: q (N+1, nq), v (N+1, nv), u (N, nu) in Pinocchio's joint order, forces (N, n_feet, 3) world [N] from
Pinocchio's contact solve (data.lambda_c), iterations, solve_s (wall time of `solve` only), build_s, converged,
kkt (the final KKT residual).
"""
from __future__ import annotations

import json
import sys
import time

import numpy as np


def build(spec: dict):
    """(shooting problem, x0, model, data-less info) from the JSON spec (see bench_peers.peer_spec)."""
    import crocoddyl
    import pinocchio as pin

    model = pin.buildModelFromUrdf(spec["urdf"], pin.JointModelFreeFlyer())
    nv = model.nv
    joint_v = {model.names[j]: model.joints[j].idx_v for j in range(2, model.njoints)}
    joint_q = {model.names[j]: model.joints[j].idx_q for j in range(2, model.njoints)}
    for name, a in spec["armature"].items():
        model.armature[joint_v[name]] = a
    state = crocoddyl.StateMultibody(model)
    actuation = crocoddyl.ActuationModelFloatingBase(state)
    nu = actuation.nu
    tau_max = np.zeros(nu)
    for name, t in spec["tau_max"].items():
        tau_max[joint_v[name] - 6] = t
    q0 = np.asarray(spec["q_start"], float)
    x0 = np.concatenate([q0, np.zeros(nv)])
    mg, h, N = float(spec["weight"]), float(spec["h"]), int(spec["n_intervals"])
    feet = spec["feet"]
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    fids = [model.getFrameId(f) for f in feet]
    ee = model.getFrameId(spec["ee_frame"])
    targets = {int(t["knot"]): t for t in spec["ee_targets"]}
    # joint position bounds as a state residual about x0 (the joints' difference is q - q0)
    lb_x = np.full(2 * nv, -np.inf)
    ub_x = np.full(2 * nv, np.inf)
    for name, (lo, hi) in spec["q_limits"].items():
        i = joint_v[name]
        lb_x[i], ub_x[i] = lo - q0[joint_q[name]], hi - q0[joint_q[name]]
    cone = crocoddyl.FrictionCone(np.eye(3), float(spec["mu"]), 4, True)

    def knot_model(k: int, terminal: bool = False):
        contacts = crocoddyl.ContactModelMultiple(state, nu)
        costs = crocoddyl.CostModelSum(state, nu)
        cons = crocoddyl.ConstraintModelManager(state, nu)
        for f, fid in zip(feet, fids):
            c = crocoddyl.ContactModel3D(state, fid, data.oMf[fid].translation.copy(), pin.LOCAL_WORLD_ALIGNED, nu,
                                         np.array(spec["baumgarte"], float))
            contacts.addContact(f, c)
            if not terminal:
                costs.addCost(f"force {f}", crocoddyl.CostModelResidual(
                    state, crocoddyl.ActivationModelWeightedQuad(np.full(3, 2.0 / mg ** 2)),
                    crocoddyl.ResidualModelContactForce(state, fid, pin.Force.Zero(), 3, nu)), 1.0)
                cons.addConstraint(f"friction {f}", crocoddyl.ConstraintModelResidual(
                    state, crocoddyl.ResidualModelContactFrictionCone(state, fid, cone, nu), cone.lb, cone.ub))
        if float(spec.get("state_weight", 0.0)) > 0.0:      # regularisation towards the start state
            costs.addCost("state", crocoddyl.CostModelResidual(
                state, crocoddyl.ResidualModelState(state, x0, nu)), float(spec["state_weight"]))
        if not terminal:
            costs.addCost("torque", crocoddyl.CostModelResidual(
                state, crocoddyl.ActivationModelWeightedQuad(2.0 / tau_max ** 2),
                crocoddyl.ResidualModelControl(state, nu)), 1.0)
            cons.addConstraint("torque limits", crocoddyl.ConstraintModelResidual(
                state, crocoddyl.ResidualModelControl(state, nu), -tau_max, tau_max))
        cons.addConstraint("joint limits", crocoddyl.ConstraintModelResidual(
            state, crocoddyl.ResidualModelState(state, x0, nu), lb_x, ub_x))
        if k in targets:
            t = targets[k]
            residual = crocoddyl.ResidualModelFrameTranslation(state, ee, np.asarray(t["position"], float), nu)
            if float(spec.get("ee_weight", 0.0)) > 0.0:       # as a cost (a penalty), else a constraint
                costs.addCost("ee", crocoddyl.CostModelResidual(state, residual), float(spec["ee_weight"]))
            else:
                tol = float(t["pos_tol"]) + 1e-6
                cons.addConstraint("ee", crocoddyl.ConstraintModelResidual(state, residual, np.full(3, -tol),
                                                                           np.full(3, tol)))
        if terminal:
            lo = np.full(2 * nv, -np.inf)
            hi = np.full(2 * nv, np.inf)
            lo[nv:], hi[nv:] = -1e-6, 1e-6
            cons.addConstraint("rest", crocoddyl.ConstraintModelResidual(
                state, crocoddyl.ResidualModelState(state, x0, nu), lo, hi))
        dam = crocoddyl.DifferentialActionModelContactFwdDynamics(state, actuation, contacts, costs, cons, 0.0, True)
        return crocoddyl.IntegratedActionModelEuler(dam, 0.0 if terminal else h)

    running = [knot_model(k) for k in range(N)]
    terminal = knot_model(N, terminal=True)
    return crocoddyl.ShootingProblem(x0, running, terminal), x0, model


def solve(spec: dict) -> dict:
    import importlib

    for first in ("pinocchio", "crocoddyl"):      # first: they load the cmeel libraries (boost) mim_solvers needs
        importlib.import_module(first)
    import mim_solvers

    t0 = time.perf_counter()
    problem, x0, model = build(spec)
    N = problem.T
    xs = [x0.copy() for _ in range(N + 1)]
    us = [m.quasiStatic(d, x0) for m, d in zip(problem.runningModels, problem.runningDatas)]
    solver = mim_solvers.SolverCSQP(problem)
    solver.termination_tolerance = float(spec["tolerance"])
    solver.max_qp_iters = int(spec["max_qp_iters"])
    solver.eps_abs, solver.eps_rel = float(spec["qp_eps_abs"]), 0.0
    solver.with_callbacks = False
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    converged = bool(solver.solve(xs, us, int(spec["max_iter"]), False))
    solve_s = time.perf_counter() - t0
    xs, us = np.array(solver.xs), np.array(solver.us)
    problem.calc(list(xs), list(us))              # the datas at the solution: the contact forces
    nf = len(spec["feet"])
    forces = np.array([np.asarray(d.differential.pinocchio.lambda_c).reshape(nf, 3) for d in problem.runningDatas])
    return {"q": xs[:, :model.nq], "v": xs[:, model.nq:], "u": us, "forces": forces,
            "iterations": int(solver.iter), "solve_s": solve_s, "build_s": build_s, "converged": converged,
            "kkt": float(solver.KKT), "constraint_norm": float(solver.constraint_norm)}


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: crocoddyl_peer.py SPEC.json OUT.npz", file=sys.stderr)
        return 2
    with open(argv[0]) as f:
        spec = json.load(f)
    out = solve(spec)
    np.savez(argv[1], **out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
