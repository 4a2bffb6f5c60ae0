"""`roloma reproduce` end to end on its quickest experiment: exit 0, the tables, the figure, the trajectories."""
import json
import subprocess
import sys


def test_reproduce_contact_switching(tmp_path):
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "reproduce", "--quick", "--only",
                          "contact_switching", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    assert "[reproduce] all problems solved" in out.stdout
    md = (tmp_path / "results.md").read_text()
    assert "making and breaking contacts" in md and "**failed**" not in md
    summary = json.loads((tmp_path / "results.json").read_text())
    m = summary["experiments"]["contact_switching"]["metrics"]
    assert m["baseline"]["drop"] > 0 and m["proposed"]["drop"] > 0     # the SUF drops while the foot is up
    assert (tmp_path / "fig6_contact_switching.png").stat().st_size > 10_000
    assert sorted(p.name for p in (tmp_path / "trajectories").iterdir()) == [
        "contact_switching_baseline.npz", "contact_switching_proposed.npz"]
    # the progress bar on stderr: a line per experiment (not a terminal)
    assert "[reproduce] contact_switching" in out.stderr
