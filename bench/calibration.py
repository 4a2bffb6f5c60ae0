"""The calibration workload every benchmark reports beside its figures, measured in the same run: machine speed
here varies 2-4x between days, so ratios to it (and to a peer) are what compare across runs.

The workload is fixed and single-threaded, and of the kind our solvers spend their time on: Pinocchio's RNEA and
CRBA on the robot model (C++, one thread) for 4,000 random states, the best of 5 repeats. `emit(row)` prints a
benchmark's JSON line with `calibration_s` and, where the row has a `mean_s`, `median_s` or `us_per_call`, its
ratio to it (`mean_over_calibration`, `median_over_calibration`, `per_call_over_calibration`).
"""
from __future__ import annotations

import json
import time
from functools import lru_cache


@lru_cache(maxsize=1)
def calibration_s(n: int = 4000, repeat: int = 5) -> float:
    """[s] the best of `repeat` runs of the fixed workload (cached per process)."""
    import numpy as np
    import pinocchio as pin

    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    m, d = robot.model, robot.model.createData()
    rng = np.random.default_rng(0)
    qs = [pin.randomConfiguration(m, -np.ones(m.nq), np.ones(m.nq)) for _ in range(64)]
    vs = [rng.standard_normal(m.nv) for _ in range(64)]
    best = float("inf")
    for _ in range(repeat):
        t0 = time.perf_counter()
        for i in range(n):
            q, v = qs[i % 64], vs[i % 64]
            pin.rnea(m, d, q, v, v)
            pin.crba(m, d, q)
        best = min(best, time.perf_counter() - t0)
    return best


def with_calibration(row: dict) -> dict:
    """`row` plus `calibration_s` and the ratios of its times to it."""
    c = calibration_s()
    out = {**row, "calibration_s": c}
    for key, name in (("mean_s", "mean"), ("median_s", "median"), ("us_per_call", "per_call")):
        if isinstance(row.get(key), (int, float)) and not isinstance(row.get(key), bool):
            out[f"{name}_over_calibration"] = row[key] * (1e-6 if key == "us_per_call" else 1.0) / c
    return out


def emit(row: dict) -> None:
    """Print one benchmark JSON line with the calibration."""
    print(json.dumps(with_calibration(row)), flush=True)
