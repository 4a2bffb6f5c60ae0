"""Progress lines: a bar redrawn in place on a terminal, a line per phase otherwise; the solver sink."""
import io
import subprocess
import sys

from roloma_planner.system.progress import Progress, solve_progress


class Terminal(io.StringIO):
    def isatty(self):
        return True


def test_progress_lines_without_a_terminal():
    """Not a terminal: one line per phase (and the last state at the end), no carriage returns."""
    out = io.StringIO()
    bar = Progress("job", stream=out)
    for i in range(5):
        bar.update("solving", None, f"iteration {i}")
    bar.update("executing", 0.5)
    bar.update("executing", 1.0)
    bar.close()
    lines = out.getvalue().splitlines()
    assert "\r" not in out.getvalue() and len(lines) == 3, lines
    assert "iteration 0" in lines[0] and "50 %" in lines[1] and "100 %" in lines[2]


def test_log_lines_keep_the_bar_on_a_terminal():
    """On a terminal a logged line clears the bar, is printed on its own line, and the bar is redrawn below it."""
    term, out = Terminal(), io.StringIO()
    bar = Progress("job", stream=term)
    bar.update("phase", 0.25)
    bar.log("a message", out)
    bar.update("phase", 0.5)
    bar.close()
    assert out.getvalue() == "a message\n"
    text = term.getvalue()
    assert text.startswith("\r\033[K[job] phase [") and " 25 %" in text
    after = text[text.index("\r\033[K", 1):]          # the clear before the message, then the redraw
    assert after.startswith("\r\033[K[job] phase [") and " 25 %" in after and text.endswith("\n")
    assert "50 %" in text


def test_solve_progress_counts_solves():
    out = io.StringIO()
    bar = Progress("plan", stream=out)
    sink = solve_progress(bar)
    for it in (0, 1, 2, 0, 1):          # NLP 1, then NLP 3 restarting its count
        sink(it, 1.0, 1e-3, 0.1)
    bar.close()
    lines = out.getvalue().splitlines()
    # a line per solve, and the last state at the end
    assert [ln.split("]")[1].split()[:2] for ln in lines] == [["solve", "1"], ["solve", "2"], ["solve", "2"]], lines
    assert "iteration 0" in lines[1] and "iteration 1" in lines[-1]


def test_plan_shows_progress_on_stderr(tmp_path):
    """`roloma plan` (not a terminal): the progress on stderr, a line per solve, the results on stdout."""
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "plan", "reach_point", "--rate-hz", "10",
                          "--out", str(tmp_path / "p.npz")], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    progress = [ln for ln in out.stderr.splitlines() if ln.startswith("[plan reach_point] solve 1")]
    assert progress and "iteration" in progress[-1], out.stderr
    assert "[plan] reach_point: Solve_Succeeded" in out.stdout and "iter " not in out.stdout
