"""Every benchmark's JSON line carries the calibration measured in the same run (bench/calibration.py)."""
import ast

from test.conftest import REPO_ROOT


def test_every_benchmark_prints_json_through_emit():
    """No benchmark prints a JSON line itself: each goes through `bench.calibration.emit`."""
    files = sorted((REPO_ROOT / "bench").glob("bench_*.py"))
    assert len(files) >= 8
    for f in files:
        tree = ast.parse(f.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "print":
                for arg in node.args:
                    assert not (isinstance(arg, ast.Call) and isinstance(arg.func, ast.Attribute)
                                and arg.func.attr == "dumps"), f"{f.name}:{node.lineno} prints json.dumps itself"
        assert "from bench.calibration import emit" in f.read_text(), f.name


def test_rows_get_the_calibration_and_ratios(monkeypatch):
    import bench.calibration as cal

    monkeypatch.setattr(cal, "calibration_s", lambda: 0.5)
    row = cal.with_calibration({"problem": "nlp1", "mean_s": 1.0, "median_s": 0.75, "iterations": 20})
    assert row["calibration_s"] == 0.5 and row["mean_over_calibration"] == 2.0 and row["median_over_calibration"] == 1.5
    assert row["problem"] == "nlp1" and row["iterations"] == 20
    assert cal.with_calibration({"us_per_call": 250.0})["per_call_over_calibration"] == 250e-6 / 0.5


def test_the_calibration_workload_runs():
    import bench.calibration as cal

    import math

    c = cal.calibration_s.__wrapped__(n=200, repeat=1)
    assert c > 0.0 and math.isfinite(c)


def test_the_peers_contact_gains_are_stable_at_every_rate():
    """Semi-implicit Euler scales the peer's contact velocity error by 1 - kd h per step: |1 - kd h| <= 1 at every
    benchmarked rate (20 Hz with Crocoddyl's 50 /s diverged: CSQP stopped after 0 iterations), 50 /s where stable."""
    from bench.bench_peers import BAUMGARTE_KD, baumgarte_gains

    for rate in (20.0, 25.0, 50.0, 100.0):
        kp, kd = baumgarte_gains(1.0 / rate)
        assert kp == 0.0 and 0.0 < kd / rate <= 1.0
        assert kd == min(BAUMGARTE_KD, rate)


def test_a_peer_that_runs_too_long_is_a_clear_error(tmp_path, monkeypatch):
    """A peer solve past PEER_TIMEOUT_S is stopped and reported as one RuntimeError line (the benchmarks record it as
    the peer's error), not a subprocess traceback."""
    import sys
    from pathlib import Path

    import pytest

    import bench.bench_peers as bp

    slow = tmp_path / "slow_peer.py"
    slow.write_text("import time\ntime.sleep(30)\n")
    monkeypatch.setattr(bp, "PEER_PYTHON", Path(sys.executable))
    monkeypatch.setattr(bp, "PEER_SCRIPT", slow)
    monkeypatch.setattr(bp, "PEER_TIMEOUT_S", 0.5)
    with pytest.raises(RuntimeError, match="did not finish within 0.5 s"):
        bp.run_peer({"n": 1}, str(tmp_path))
