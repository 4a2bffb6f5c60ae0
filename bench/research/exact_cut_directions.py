"""Exact cuts per mesh point and round (`planner.EXACT_CUT_DIRECTIONS`): the worst direction only, or with the next
hull facets nearer than the cut's force. Wheel and lever at RATE Hz, start fixed at the standing pose, an unseen pose
(0.08 m, 0.04 m, -0.2 rad) and the simulator's settled stance; NLP 1 once per start, then the exact-robust NLP 3
with the floor and `rounds` re-solves for each setting, from the same NLP 1 solution.

    python -m bench.research.exact_cut_directions [RATE] [ROUNDS] [DIRECTIONS ...]    (default 25 3 1 4)

Prints one JSON line per (task, start, directions): re-solves, cuts, mesh points still below the baseline, the
smallest margin [N], the exact SUF mean's gain [%], NLP 3's solve time summed over its solves [s] and the
calibration of `bench.calibration`.
"""
from __future__ import annotations

import copy
import json
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def _settled(robot):
    from roloma_sim.simulator import Simulator

    sim = Simulator(robot, mode="teleop")
    sim.run(3.0)
    return sim.robot_state()[0]


def main(argv: list[str]) -> int:
    from roloma_planner.cli.args import ArgumentParser, positive_float, positive_int
    from roloma_planner.nlp.transcription import PlanningError
    from roloma_planner.validation import ValidationError, check_rate_hz

    ap = ArgumentParser(prog="python -m bench.research.exact_cut_directions", description=__doc__.split("\n\n")[0])
    ap.add_argument("rate", nargs="?", type=positive_float, default=25.0, help="[Hz] (default 25)")
    ap.add_argument("rounds", nargs="?", type=positive_int, default=3, help="re-solves at most (default 3)")
    ap.add_argument("directions", nargs="*", type=positive_int, default=[1, 4],
                    help="cut directions per mesh point and round to compare (default 1 4)")
    args = ap.parse_args(argv)
    try:
        check_rate_hz(args.rate, "RATE")
    except ValueError as e:
        ap.error(str(e))
    try:
        return _run(args.rate, args.rounds, args.directions)
    except (ValidationError, PlanningError) as e:      # a problem that cannot be posed at this rate
        print(f"{ap.prog}: error: {e}", file=sys.stderr)
        return 2


def _run(rate: float, rounds: int, settings: list[int]) -> int:
    from bench.calibration import calibration_s
    from roloma_planner import planner
    from roloma_planner.model.robot import load_robot
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.nlp.transcription import solve
    from roloma_planner.tasks import get_task

    robot = load_robot()
    starts = {"standing": robot.q_standing.copy(), "unseen": robot.standing(0.08, 0.04, -0.2),
              "settled": _settled(robot)}
    cal = calibration_s()
    for task in ("turn_wheel", "pull_lever"):
        for start, q0 in starts.items():
            pb = get_task(task).problem(robot, q0, None, {"rate_hz": rate}, "robust", start="fixed")
            pb.robust_formulation = "vertices"
            b = copy.copy(pb)
            b.objective = "baseline"
            r1 = solve(b, progress=None)
            if not r1.success:
                print(json.dumps({"task": task, "start": start, "error": r1.reason}), flush=True)
                continue
            base = exact_suf_profile(robot, r1.trajectory).suf
            for nd in settings:
                planner.EXACT_CUT_DIRECTIONS = nd
                r3 = planner.solve_robust(pb, guess=r1.trajectory, progress=None, exact_floor_rounds=rounds)
                row = {"task": task, "start": start, "rate_hz": rate, "directions": nd, "success": r3.success}
                if r3.success:
                    ex = exact_suf_profile(robot, r3.trajectory).suf
                    ef = r3.stats.get("exact_floor", {})
                    row.update(resolves=ef.get("rounds"), cuts=ef.get("cuts"), points_below=ef.get("points_below"),
                               margin_n=float(np.min(ex - base)), gain_pct=100.0 * (ex.mean() / base.mean() - 1.0),
                               first_solve_s=ef.get("first_solve_s"), solve_s=r3.solve_time_s,
                               iterations=r3.iterations, error=ef.get("error"))
                row["calibration_s"] = cal
                print(json.dumps(row), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
