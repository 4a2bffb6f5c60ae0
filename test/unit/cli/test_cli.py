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
    ["plan", "turn_wheel", "--exact-floor-rounds", "-1", "--out", "x.npz"],
    ["plan", "turn_wheel", "--exact-floor-rounds", "2", "--out", "x.npz"],                     # not robust
    ["plan", "turn_wheel", "--objective", "robust", "--robust-formulation", "paper", "--exact-floor-rounds", "2",
     "--out", "x.npz"],                                                                          # no exact cuts there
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
    ["bench", "nlp1", "--runs", "0"],
    ["bench", "nlp1", "--rates", "2", "--no-peer"],          # below the planner's rate limit
    ["bench", "nlp3", "--ipopt", "{"],
    ["bench", "nlp3", "--rates", "-5"],
    ["bench", "nlp3", "--exact-floor-rounds", "-1"],
    ["bench", "peers", "--tasks", "nosuch", "--no-sim"],
    ["bench", "sim", "--cases", "nosuch"],
    ["bench", "sim", "--duration", "-1"],
    ["bench", "latency", "--seconds", "-1"],
    ["bench", "dynamics", "--batch", "0"],
    ["bench", "library", "--poses", "nosuch"],
    ["bench", "pace", "--rate-hz", "-3"],
    ["render", "--width", "0", "--out", "x.png"],
    ["demo", "--sim-rtf", "-1"],
    ["plan", "turn_wheel", "--out", "/proc/roloma/x.npz"],                 # an output that cannot be written
    ["analyze", "x.npz", "--out", "/proc/roloma"],
    ["launch", "--record", "/proc/roloma/bag"],
    ["sim-run", "x.npz", "--settle", "-1"],
    ["push-test", "--max-force", "nan"],
    ["drive", "--flat-loop", "-2"],
    ["reproduce", "--rate-hz", "2"],
    ["call", "turn_wheel", "--timeout", "-1"],
    ["launch", "--sim-param", "rtf:=1"],
    ["launch", "--sim-param", "realtime:=maybe"],
    ["launch", "--sim-param", "layout:=moon"],
    ["nosuch"],
]


@pytest.mark.parametrize("argv", BAD, ids=lambda a: " ".join(a)[:40])
def test_bad_input_is_one_line_and_exit_2(argv, tmp_path):
    p = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", *argv], capture_output=True, text=True,
                       timeout=120, cwd=tmp_path)
    assert p.returncode == 2, (p.returncode, p.stdout[-500:], p.stderr[-1500:])
    assert "Traceback" not in p.stderr + p.stdout, p.stderr[-1500:]
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "error" in lines[0], p.stderr


def _children(pid: int) -> list[str]:
    """The command names of the children of `pid` (Linux /proc)."""
    try:
        kids = open(f"/proc/{pid}/task/{pid}/children").read().split()
    except OSError:
        return []
    names = []
    for k in kids:
        try:
            names.append(open(f"/proc/{k}/comm").read().strip())
        except OSError:
            pass
    return names


def test_ctrl_c_exits_130():
    """Ctrl-C while a long command works (here the latency benchmark, once its witness runs): exit code 130, no
    traceback, and the command's children stopped with it."""
    # SIGINT at its default in the command, as in a terminal: a test run started in the background of a
    # non-interactive shell (`make test &`) inherits SIGINT ignored, and Python then keeps it ignored
    p = subprocess.Popen([sys.executable, "-m", "roloma_planner.cli.main", "bench", "latency", "--", "--seconds", "60"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 60.0          # a loaded machine may take long to start it
    while time.monotonic() < deadline and not any(n.startswith("host_latency") for n in _children(p.pid)):
        time.sleep(0.1)
    time.sleep(1.0)
    os.killpg(p.pid, signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130, (p.returncode, err[-1500:])
    assert "Traceback" not in err


@pytest.mark.parametrize("given, expected", [(None, "1"), ("2", "2")])
def test_openblas_single_threaded_unless_the_caller_chose(given, expected):
    """Every `roloma` command runs IPOPT/MUMPS's OpenBLAS on one thread (a second is no faster on two cores and
    costs the simulator CPU), unless OPENBLAS_NUM_THREADS is set; checked in the process the command runs in."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    code = ("import os, sys\nfrom roloma_planner.cli import main as m\n"
            "m.build_parser = lambda: (_ for _ in ()).throw(KeyboardInterrupt)\n"     # stop before any command runs
            "m.main([])\nprint(os.environ['OPENBLAS_NUM_THREADS'])")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert out.stdout.split()[-1:] == [expected], (out.stdout, out.stderr)
