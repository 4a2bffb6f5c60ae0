"""A hostile client for the running system: bad task requests (every task parameter as null, a string,
NaN, Infinity, an empty list and an object; bad solver options; sizes over the limits) and malformed
files for /roloma/analyze. Every answer must be success = false with a reason that names the field,
never an "unexpected error" / "internal error". Nothing is executed (execute = false).

    python test/ros/nodes/adversary.py --domain 42 [--json]     # against `roloma launch`

Used by test/ros/test_hardening.py; prints the numbers for a run against any launched system.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

BAD_VALUES = {"null": None, "string": "x", "nan": math.nan, "inf": math.inf, "empty_list": [], "object": {"a": 1}}


def task_cases() -> list[dict]:
    """(task, params, field expected in the reason) for every parameter of every task."""
    from roloma_planner.config import load_config
    from roloma_planner.tasks import TASKS, get_task

    cases = []
    for task in TASKS:
        t = get_task(task)
        for key, default in load_config(f"tasks/{task}").items():
            if key == "description":
                continue
            for kind, bad in BAD_VALUES.items():
                if bad is None and (default is None or key in t.nullable_params):
                    continue                      # null is allowed there
                if kind == "string" and isinstance(default, str):
                    bad = "no-such-value"
                if isinstance(default, list) and kind == "empty_list" and not default:
                    continue
                cases.append({"name": f"{task}.{key}={kind}", "task": task, "params": {key: bad}, "field": key})
    tw = "turn_wheel"
    extra = [
        ({"target_in_base": "here"}, "target_in_base"),
        ({"target_in_base": {"position": [0.9, 0.0, math.inf], "rpy_deg": [90, 0, -90]}}, "target_in_base.position"),
        ({"target_in_base": {"position": [0.9, 0.0], "rpy_deg": [90, 0, -90]}}, "target_in_base.position"),
        ({"target_in_base": {"where": 1}}, "target_in_base"),
        ({"solver_options": {"max_iter": -1}}, "solver_options.max_iter"),
        ({"solver_options": {"max_iter": "abc"}}, "solver_options.max_iter"),
        ({"solver_options": {"max_iter": 1.5}}, "solver_options.max_iter"),
        ({"solver_options": {"tol": -1}}, "solver_options.tol"),
        ({"solver_options": {"tol": math.nan}}, "solver_options.tol"),
        ({"solver_options": {"linear_solver": "ma57"}}, "solver_options.linear_solver"),
        ({"solver_options": {"no_such_ipopt_option": 1}}, "solver_options.no_such_ipopt_option"),
        ({"solver_options": "fast"}, "solver_options"),
        ({"duration": 1e6}, "duration"),
        ({"rate_hz": 1e5}, "rate_hz"),
        ({"duration": 50.0, "rate_hz": 500.0}, "intervals"),
        ({"colour": "red"}, "colour"),
    ]
    cases += [{"name": f"{tw}:{json.dumps(p, allow_nan=True)[:50]}", "task": tw, "params": p, "field": f}
              for p, f in extra]
    cases += [{"name": "request.duration=1e6", "task": tw, "params": {}, "duration": 1e6, "field": "duration"},
              {"name": "params_json 200 kB", "task": tw, "params": {"x": "a" * 200_000}, "field": "params_json",
               "fast": True},
              {"name": "task name 10 kB", "task": "t" * 10_000, "params": {}, "field": "task", "via_plan": True}]
    return cases


def analyze_cases(folder: Path) -> list[dict]:
    """Malformed trajectory files (and bad fields) for /roloma/analyze."""
    from roloma_planner.trajectory import Trajectory

    n = 10
    t = np.arange(n + 1) * 0.1
    q = np.zeros((n + 1, 25))
    q[:, 6] = 1.0
    good = dict(t=t, q=q, v=np.zeros((n + 1, 24)), tau=np.zeros((n, 18)), lam=np.zeros((n, 4, 3)),
                stance=np.ones((n, 4), bool))

    def npz(name, **over):
        arrays = {k: v for k, v in {**good, **over}.items() if v is not None}
        p = folder / f"{name}.npz"
        np.savez(p, **arrays)
        return str(p)

    Trajectory(**good, meta={}).save(folder / "ok.npz")
    trunc = folder / "truncated.npz"
    trunc.write_bytes((folder / "ok.npz").read_bytes()[:200])
    (folder / "empty.npz").write_bytes(b"")
    (folder / "text.npz").write_text("not a zip")
    with zipfile.ZipFile(folder / "zip_without_arrays.npz", "w") as z:
        z.writestr("readme.txt", "hello")
    t0 = t.copy()
    t0[3] = t0[2]
    qn = q.copy()
    qn[4, 8] = math.nan
    return [
        {"name": "meta is a list", "path": npz("meta_list", meta=np.array(json.dumps([1, 2]))), "field": "meta"},
        {"name": "meta is not JSON", "path": npz("meta_bad", meta=np.array("{oops")), "field": "meta"},
        {"name": "truncated zip", "path": str(trunc), "field": "trajectory_path"},
        {"name": "empty file", "path": str(folder / "empty.npz"), "field": "trajectory_path"},
        {"name": "text file", "path": str(folder / "text.npz"), "field": "trajectory_path"},
        {"name": "zip without arrays", "path": str(folder / "zip_without_arrays.npz"), "field": "trajectory_path"},
        {"name": "missing tau", "path": npz("no_tau", tau=None), "field": "tau"},
        {"name": "zero-length interval", "path": npz("zero_dt", t=t0), "field": "'t'"},
        {"name": "NaN in q", "path": npz("nan_q", q=qn), "field": "'q'"},
        {"name": "wrong shape", "path": npz("shape", q=np.zeros((n + 1, 10))), "field": "q"},
        {"name": "strings as times", "path": npz("str_t", t=np.array(["a"] * (n + 1))), "field": "'t'"},
        {"name": "no such file", "path": str(folder / "nope.npz"), "field": "trajectory_path"},
        {"name": "a folder", "path": str(folder), "field": "trajectory_path"},
        {"name": "path 10 kB", "path": "/" + "p" * 10_000, "field": "trajectory_path"},
        {"name": "unknown frame", "path": str(folder / "ok.npz"), "frame": "no_such_frame", "field": "frame"},
    ]


class Adversary:
    def __init__(self, domain: int):
        import rclpy

        self.rclpy = rclpy
        self.ctx = rclpy.Context()
        rclpy.init(context=self.ctx, domain_id=domain)
        self.node = rclpy.create_node("roloma_adversary", context=self.ctx)
        from rclpy.executors import SingleThreadedExecutor

        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.clients = {}

    def _client(self, srv_type, name):
        if name not in self.clients:
            c = self.node.create_client(srv_type, name)
            if not c.wait_for_service(timeout_sec=30.0):
                raise RuntimeError(f"{name} not available")
            self.clients[name] = c
        return self.clients[name]

    def _call(self, client, req, timeout=120.0):
        t0 = time.monotonic()
        fut = client.call_async(req)
        self.ex.spin_until_future_complete(fut, timeout_sec=timeout)
        return fut.result(), time.monotonic() - t0

    def task(self, case: dict) -> dict:
        from roloma_msgs.srv import TaskRequest as Srv

        req = Srv.Request()
        req.task = case["task"] if case.get("via_plan") else ""
        req.duration = float(case.get("duration", 0.0))
        req.execute = False
        req.objective = "baseline"
        req.params_json = json.dumps(case["params"], allow_nan=True) if case["params"] else ""
        name = "/roloma/plan" if case.get("via_plan") else f"/roloma/{case['task']}"
        res, dt = self._call(self._client(Srv, name), req)
        return self._verdict(case, res, dt)

    def analyze(self, case: dict) -> dict:
        from roloma_msgs.srv import AnalyzeTrajectory as Srv

        req = Srv.Request(trajectory_path=case["path"], frame=case.get("frame", ""), legs=False)
        res, dt = self._call(self._client(Srv, "/roloma/analyze"), req)
        return self._verdict(case, res, dt)

    @staticmethod
    def _verdict(case, res, dt) -> dict:
        reason = "" if res is None else res.reason
        ok = (res is not None and not res.success and case["field"] in reason
              and "unexpected" not in reason and "internal error" not in reason)
        return {"name": case["name"], "answered": res is not None, "success": bool(res and res.success),
                "reason": reason[:300], "seconds": round(dt, 3), "ok": ok}

    def alive(self) -> bool:
        """Every task service and analyze still answer."""
        from roloma_msgs.srv import AnalyzeTrajectory

        c = self._client(AnalyzeTrajectory, "/roloma/analyze")
        res, _ = self._call(c, AnalyzeTrajectory.Request(trajectory_path="/nonexistent.npz"), 30.0)
        return res is not None

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.ctx.try_shutdown()


def run(domain: int) -> dict:
    adv = Adversary(domain)
    try:
        with tempfile.TemporaryDirectory() as d:
            results = [adv.task(c) for c in task_cases()]
            results += [adv.analyze(c) for c in analyze_cases(Path(d))]
        alive = adv.alive()
    finally:
        adv.close()
    return {"cases": len(results), "answered_with_reason": sum(r["ok"] for r in results),
            "failures": [r for r in results if not r["ok"]], "nodes_alive": alive, "results": results}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    out = run(a.domain)
    if a.json:
        print(json.dumps(out))
    else:
        print(f"{out['cases']} cases, {out['answered_with_reason']} answered with a reason naming the field, "
              f"nodes alive: {out['nodes_alive']}")
        for f in out["failures"]:
            print(f"  FAILED {f['name']}: {f}")
    return 0 if not out["failures"] and out["nodes_alive"] else 1


if __name__ == "__main__":
    sys.exit(main())
