"""The `roloma` command line: bad input is one line on stderr and exit code 2, never a traceback; Ctrl-C
exits with 130."""
import os
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.timeout(300)

BAD = [
    ["plan", "turn_wheel", "--params", "{bad", "--out", "x.npz"],
    ["plan", "turn_wheel", "--params", "[1]", "--out", "x.npz"],
    ["plan", "nosuch", "--out", "x.npz"],
    ["plan", "turn_wheel", "--rate-hz", "x", "--out", "x.npz"],
    ["plan", "turn_wheel", "--target", "1,2", "--out", "x.npz"],
    ["render", "--q", "1,x", "--out", "x.png"],
    ["render", "--q", "1,2,3", "--out", "x.png"],
    ["joy", "--script", "vx:3"],
    ["joy", "--script", "vz=1:3"],
    ["joy", "--rate-hz", "0"],
    ["replay", "nowhere", "--speed", "1"],
    ["replay", ".", "--speed", "0"],
    ["launch", "--config", "nope"],
    ["launch", "--sim-rtf", "0"],
    ["call", "turn_whel"],
    ["call", "turn_wheel", "--target", "1,x"],
    ["call", "turn_wheel", "--params", "{"],
    ["sim-run", "nowhere.npz"],
    ["analyze", "nowhere.npz"],
    ["push-test", "--directions", "-3"],
    ["bench", "nosuch"],
    ["nosuch"],
]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a)[:40])
def test_bad_input_is_one_line_and_exit_2(argv, tmp_path):
    p = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", *argv], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)
    assert p.returncode == 2, (p.returncode, p.stdout[-500:], p.stderr[-1500:])
    assert "Traceback" not in p.stderr + p.stdout, p.stderr[-1500:]
    last = p.stderr.strip().splitlines()[-1]
    assert "error" in last, p.stderr


def test_ctrl_c_exits_130():
    p = subprocess.Popen([sys.executable, "-m", "roloma_planner.cli.main", "bench", "latency", "--", "--seconds", "60"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    time.sleep(4.0)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=30)
    assert p.returncode == 130, (p.returncode, err[-1500:])
    assert "Traceback" not in err
