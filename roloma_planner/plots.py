"""Plots and tables of SUF profiles (matplotlib with the Agg backend: no display needed).

`plot_suf` draws SUF-over-time curves on one axis like the paper's Fig. 4c (baseline vs robust) and
Fig. 5 (the full robot solid, one dashed line per faulted leg); `write_suf_csv` writes the same data
as a table.
"""
from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

LEG_LABELS = ("LF", "LH", "RF", "RH")


def _is_dashed(label: str, dashed) -> bool:
    if dashed is not None:
        return label in dashed
    lab = label.strip()
    return lab in LEG_LABELS or lab.split()[0] in LEG_LABELS or lab.lower().startswith(("without", "fault", "leg"))


def plot_suf(profiles: dict, path, title: str | None = None, dashed=None, ylabel: str = "SUF [N]",
             dpi: int = 120) -> Path:
    """PNG of SUF over time. profiles: {label: (t, suf)} (arrays of equal length per label).

    Labels that name a leg ("LF", "RH fault", ...) or start with "without"/"fault"/"leg" are drawn
    dashed (or exactly the labels in `dashed`), the others solid. Returns the path written."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.5, 3.6))
    try:
        for i, (label, (t, suf)) in enumerate(profiles.items()):
            t, suf = np.asarray(t, dtype=float), np.asarray(suf, dtype=float)
            d = _is_dashed(label, dashed)
            ax.plot(t, suf, "--" if d else "-", lw=1.3 if d else 2.0, label=label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        if title:
            ax.set_title(title)
        if profiles:
            ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        fig.savefig(path, dpi=dpi)
    finally:
        plt.close(fig)
    return path


def write_suf_csv(path, t, suf, binding=None, legs: dict | None = None, extra: dict | None = None) -> Path:
    """CSV with columns t, suf, binding, then suf_<leg> per faulted-leg profile (`legs`:
    {leg: suf array}), then any `extra` columns. One row per mesh point."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    t = np.asarray(t, dtype=float)
    suf = np.asarray(suf, dtype=float)
    binding = list(binding) if binding is not None else [""] * len(t)
    legs = legs or {}
    extra = extra or {}
    header = ["t", "suf", "binding"] + [f"suf_{leg}" for leg in legs] + list(extra)
    cols = [np.asarray(v) for v in legs.values()] + [np.asarray(v) for v in extra.values()]
    for c in cols:
        if len(c) != len(t):
            raise ValueError(f"column of length {len(c)} for {len(t)} mesh points")
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k in range(len(t)):
            w.writerow([f"{t[k]:.6g}", f"{suf[k]:.6f}", binding[k]] + [f"{float(c[k]):.6f}" if
                                                                        np.issubdtype(c.dtype, np.number)
                                                                        else c[k] for c in cols])
    return path
