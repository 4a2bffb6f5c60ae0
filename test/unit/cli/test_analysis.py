"""roloma_planner/cli/analysis.py's pieces that need no SUF analysis (the analyses run in test_cli.py and
test/integration/test_nlp3.py)."""
from types import SimpleNamespace

import numpy as np

from roloma_planner.cli.analysis import _against_baseline


def test_against_baseline_counts_the_points_below_the_planned_baseline_at_the_plan_frame_only():
    traj = SimpleNamespace(meta={"nlp3": {"frame": "ee", "baseline_suf_exact": [10.0, 10.0, 10.0]}})
    out = _against_baseline(traj, "ee", np.array([9.0, 10.0, 12.0]))
    assert out == {"baseline_suf_exact": [10.0, 10.0, 10.0], "baseline_suf_exact_mean": 10.0,
                   "points_below_baseline": 1}
    assert _against_baseline(traj, "base", np.array([9.0, 10.0, 12.0])) == {}      # another frame
    assert _against_baseline(traj, "ee", np.array([9.0, 10.0])) == {}             # another mesh
    assert _against_baseline(SimpleNamespace(meta={}), "ee", np.array([1.0])) == {}   # a baseline plan
