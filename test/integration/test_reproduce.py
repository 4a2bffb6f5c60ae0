"""`roloma reproduce` end to end on its quickest experiment: exit 0, the tables, the figure, the trajectories."""
import json
import subprocess
import sys

import pytest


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


def test_reproduce_the_incremental_weight_table(tmp_path):
    """Sec. 4.6's weights: the table of trials beside the paper's 4.1 kg, and the plan's predictions."""
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "reproduce", "--quick", "--only",
                          "bucket_weights", "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    md = (tmp_path / "results.md").read_text()
    assert "| heaviest bucket lifted (same plan, executed) |" in md and "| 4.1 | kg |" in md
    m = json.loads((tmp_path / "results.json").read_text())["experiments"]["bucket_weights"]["metrics"]
    assert m["heaviest_lifted_kg"] >= m["planned_mass_kg"] and m["failed_kg"] > m["heaviest_lifted_kg"]
    assert m["failure"] in ("fall", "foot slip", "torque saturation", "arm yields")
    assert set(m["predicted_heaviest_kg"]) >= {"exact along the rope", "PD along the rope", "paper's SUF", "exact SUF"}
    rows = [ln for ln in md.splitlines()
            if ln.startswith("| ") and ln.split("|")[2].strip() in ("yes", "no") and "kg" not in ln]
    assert len(rows) >= 2 and rows[-1].split("|")[2].strip() == "no"      # trials until the first failure


def test_reproduce_the_pick_up_its_leg_faults_and_the_gate(tmp_path):
    """Fig. 5: the pick-up's SUF with every leg and each leg faulted, its figure, and the plan executed; the gate
    pushed open on the ramp, its SUF profiles and the hinge's measured opening."""
    out = subprocess.run([sys.executable, "-m", "roloma_planner.cli.main", "reproduce", "--quick", "--only",
                          "pick_up", "gate_on_ramp", "--out", str(tmp_path)], capture_output=True, text=True,
                         timeout=600)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-2000:]
    md = (tmp_path / "results.md").read_text()
    assert "picking an object up from the floor" in md and "| SUF mean, LF faulted |" in md
    m = json.loads((tmp_path / "results.json").read_text())["experiments"]["pick_up"]["metrics"]
    assert all(lm["mean"] < m["full_mean"] for lm in m["legs"].values())
    assert m["executed"]["done"] and m["executed"]["lift_achieved_m"] >= 0.3
    assert (tmp_path / "fig5_pick_up_leg_faults.png").stat().st_size > 10_000
    g = json.loads((tmp_path / "results.json").read_text())["experiments"]["gate_on_ramp"]["metrics"]
    assert g["incline_deg"] == pytest.approx(8.0) and g["executed"]["done"] and g["executed"]["opened_deg"] >= 60.0
    assert 0 < g["suf_min"] <= g["suf_exact_min"] + 1e-6          # the paper's value bounds the exact one
    assert (tmp_path / "fig_gate_on_ramp_suf.png").stat().st_size > 10_000
