"""`roloma reproduce`: re-run the paper's experiments; tables and figures beside the paper's numbers.

    roloma reproduce --quick                 # 20 Hz everywhere (a few minutes)
    roloma reproduce --out out/paper         # 50 Hz (the rate of the paper's Table 1)
    roloma reproduce --only wheel_lever footstep --rate-hz 25

Writes into --out (default out/reproduce):
  fig4c_wheel_lever_suf.png   SUF over time, baseline vs proposed, hand wheel and lever (Fig. 4c)
  fig5_pick_up_leg_faults.png SUF over time of the pick-up, every leg and each leg faulted (Fig. 5b)
  fig_gate_on_ramp_suf.png    SUF over time of the gate pushed open standing on the ramp (the paper's and exact)
  fig6_contact_switching.png  SUF over time while the right-hind foot is lifted (Fig. 6)
  fig8_rope_pull_suf.png      SUF over time of the rope pull with the steps shaded (Fig. 8)
  fig10_footsteps.png         feet, support polygons and projected CoM, nominal/baseline/proposed (Fig. 10)
  results.md, results.csv     every figure of merit, ours beside the paper's
  results.json                all metrics and settings
  suf_<experiment>.csv        the SUF profiles (one row per mesh point)
  trajectories/*.npz          every solved trajectory (`roloma analyze` reads them)
Exit code 0 if every problem was solved, 1 otherwise (the rest is still written).
"""
from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import sys
import time
import traceback
from pathlib import Path

from roloma_planner.cli.args import ArgumentParser, UsageError, description, output_dir, positive_float

EXPERIMENTS = ("wheel_lever", "contact_switching", "footstep", "pick_up", "gate_on_ramp", "rope_pull", "bucket_weights",
               "pushes")
QUICK_RATE = 20.0
FULL_RATE = 50.0
COLORS = {"baseline": "tab:blue", "proposed": "tab:orange", "nominal": "tab:blue", "exact-robust": "tab:green"}
FOOT_COLORS = {"nominal": "tab:blue", "baseline": "tab:orange", "proposed": "tab:green"}


def register(subparsers) -> None:
    s = subparsers.add_parser("reproduce", help="re-run the paper's experiments: tables and figures",
                              description=description(__doc__))
    s.add_argument("--out", type=output_dir, default="out/reproduce", help="output directory")
    s.add_argument("--quick", action="store_true", help=f"low rates for speed ({QUICK_RATE:g} Hz instead of "
                                                        f"{FULL_RATE:g} Hz)")
    s.add_argument("--rate-hz", type=positive_float,
                   help="transcription rate [Hz] for every experiment (overrides --quick)")
    s.add_argument("--only", nargs="+", choices=EXPERIMENTS, help="run only these experiments")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from roloma_planner.system.progress import Progress

    rate = args.rate_hz or (QUICK_RATE if args.quick else FULL_RATE)
    from roloma_planner.validation import ValidationError, check_rate_hz

    try:
        check_rate_hz(rate, "--rate-hz")
    except ValidationError as e:
        raise UsageError(str(e)) from None
    if args.quiet:
        return reproduce(args.out, rate, args.only or EXPERIMENTS, None)
    bar = Progress("reproduce")
    try:
        return reproduce(args.out, rate, args.only or EXPERIMENTS, lambda m: bar.log(f"[reproduce] {m}", sys.stdout),
                         bar)
    finally:
        bar.close()


def _print(msg: str) -> None:
    print(f"[reproduce] {msg}", flush=True)


# ---- running --------------------------------------------------------------------------------------------
def run_experiments(rate: float, which=EXPERIMENTS, progress=None, bar=None) -> dict:
    """{name: Experiment or list of them (wheel_lever: [wheel, lever]) or the error text}. `progress(message)`
    logs; `bar` (a `Progress`) shows which experiment of how many is running."""
    from roloma_planner.cli import experiments as ex
    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    calls = {
        "wheel_lever": lambda: [ex.wheel_lever(task, rate_hz=rate, robot=robot, progress=progress,
                                               posture_bound_every=4 if rate <= QUICK_RATE else 10,
                                               formulations=("paper", "vertices"))
                                for task in ("turn_wheel", "pull_lever")],
        "contact_switching": lambda: ex.contact_switching(rate_hz=rate, robot=robot, progress=progress),
        "footstep": lambda: ex.footstep_optimisation(rate_hz=rate, robot=robot, progress=progress,
                                                     formulations=("paper", "vertices")),
        "pick_up": lambda: ex.pick_up(rate_hz=rate, robot=robot, progress=progress),
        "gate_on_ramp": lambda: ex.gate_on_ramp(rate_hz=rate, robot=robot, progress=progress),
        "rope_pull": lambda: ex.rope_pull(rate_hz=rate, robot=robot, progress=progress),
        "bucket_weights": lambda: ex.bucket_weights(rate_hz=rate, robot=robot, progress=progress),
        # pushes in the simulator on the wheel, lever and footstep plans (planned here unless their experiments ran)
        "pushes": lambda: ex.push_decision(_push_plans(out, calls), n_others=2 if rate <= QUICK_RATE else 4,
                                           robot=robot, progress=progress),
    }
    out = {}
    for i, name in enumerate(which):
        t0 = time.perf_counter()
        if bar is not None:
            bar.update(name, i / len(which), f"experiment {i + 1} of {len(which)}")
        try:
            out[name] = calls[name]()
        except Exception as e:   # noqa: BLE001 - one failed experiment must not lose the others
            out[name] = f"{type(e).__name__}: {e}\n{traceback.format_exc()}"
            if progress:
                progress(f"{name} failed: {type(e).__name__}: {e}")
        if progress:
            progress(f"{name} done in {time.perf_counter() - t0:.1f} s")
    return out


PUSHED_RUNS = ("baseline", "proposed", "exact-robust")


def _push_plans(out: dict, calls: dict) -> dict:
    """label -> Run of the plans the push experiment pushes: the wheel's, the lever's and the footstep
    experiment's baseline, paper-robust ('proposed') and exact-robust runs, reused from `out` when those
    experiments ran (else planned with `calls`)."""
    wl = out.get("wheel_lever") if isinstance(out.get("wheel_lever"), list) else calls["wheel_lever"]()
    fs = out.get("footstep") if not isinstance(out.get("footstep", ""), str) else calls["footstep"]()
    return {f"{e.name} {lab}": r for e in [*wl, fs] for lab, r in e.runs.items() if lab in PUSHED_RUNS}


def reproduce(out_dir, rate: float, which=EXPERIMENTS, progress=_print, bar=None) -> int:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = run_experiments(rate, which, progress, bar)
    if bar is not None:
        bar.update("writing tables and figures", 1.0)
    files = write_outputs(out, res, rate, time.perf_counter() - t0)
    if progress:
        for f in files:
            progress(f"wrote {f}")
    ok = all(not isinstance(v, str) and all(e.success for e in (v if isinstance(v, list) else [v]))
             for v in res.values())
    if progress:
        progress("all problems solved" if ok else "some problems were not solved (see results.md)")
    return 0 if ok else 1


# ---- outputs ----------------------------------------------------------------------------------------------
def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _fmt(v, nd=1, unit: str = "", quantity: str = "") -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if "residual" in quantity:
            return f"{v:.1e}"
        if unit in ("m", "m^2"):
            return f"{v:.3f}"
        return f"{v:.{nd}f}"
    return str(v)


def _wheel_lever_rows(add, e) -> None:
    """Rows of one wheel or lever experiment: the paper's SUF and the exact SUF of both plans, solve stats."""
    m, p = e.metrics, e.paper
    for who in ("baseline", "proposed"):
        add(e.name, f"{who} SUF min", m.get(f"{who}_min"), p.get(f"{who}_min"))
        add(e.name, f"{who} SUF max", m.get(f"{who}_max"), p.get(f"{who}_max"))
        add(e.name, f"{who} SUF mean", m.get(f"{who}_mean"))
    add(e.name, "mean increase (of the mean SUF)", m.get("increase_pct"), p.get("increase_pct"), "%")
    add(e.name, "mean of per-point increases", m.get("mean_pointwise_increase_pct"), p.get("increase_pct"), "%")
    add(e.name, "smallest per-point margin proposed - baseline", m.get("min_margin"), None)
    add(e.name, "proposed >= baseline at every mesh point", m.get("dominates"), True, "")
    x = m.get("exact", {})
    for who in ("baseline", "proposed"):
        add(e.name, f"{who} exact SUF mean", x.get(f"{who}_mean"))
        add(e.name, f"{who} exact SUF min", x.get(f"{who}_min"))
    add(e.name, "mean increase of the exact SUF", x.get("increase_pct"), None, "%")
    add(e.name, "exact: proposed >= baseline at every mesh point", x.get("dominates"), None, "")
    x = m.get("exact_robust", {})
    if x:
        r = e.runs["exact-robust"]
        nlp3 = r.trajectory.meta.get("nlp3", {}) if r.trajectory is not None else {}
        add(e.name, f"exact-robust ({nlp3.get('vertices', '?')} vertices) exact SUF mean", x.get("proposed_mean"))
        add(e.name, "exact-robust exact SUF min", x.get("proposed_min"))
        add(e.name, "exact-robust: mean increase of the exact SUF", x.get("increase_pct"), None, "%")
        add(e.name, "exact-robust: smallest per-point margin of the exact SUF", x.get("min_margin"), None)
        add(e.name, "exact-robust: >= baseline at every mesh point", x.get("dominates"), None, "")
        cert = nlp3.get("certified_suf", [])
        if cert:
            add(e.name, "exact-robust certified lower bound (mean)", sum(cert) / len(cert))
        add(e.name, "exact-robust iterations", r.iterations, None, "")
        add(e.name, "exact-robust solve time", r.solve_s, None, "s")
    b = m.get("posture_bound", {})
    add(e.name, "exact SUF bound over every posture (mean, footholds fixed)", b.get("bound_mean"))
    add(e.name, "largest possible increase of the exact SUF (bound vs baseline)", b.get("max_increase_pct"), None, "%")
    for who in ("baseline", "proposed"):
        r = e.runs[who]
        add(e.name, f"{who} iterations", r.iterations, None, "")
        add(e.name, f"{who} solve time", r.solve_s, None, "s")
        add(e.name, f"{who} EoM residual / mg", r.checks.get("eom_rel"), None, "")


def table_rows(res: dict) -> list[dict]:
    """Flat rows (experiment, quantity, ours, paper, unit) for results.csv / results.md."""
    rows = []

    def add(exp, q, ours, paper=None, unit="N"):
        rows.append({"experiment": exp, "quantity": q, "ours": ours, "paper": paper, "unit": unit})

    for e in res.get("wheel_lever", []) if isinstance(res.get("wheel_lever"), list) else []:
        _wheel_lever_rows(add, e)
    e = res.get("contact_switching")
    if e is not None and not isinstance(e, str):
        for who in ("baseline", "proposed"):
            m = e.metrics.get(who, {})
            add(e.name, f"{who} SUF before swing (mean)", m.get("before_mean"))
            add(e.name, f"{who} SUF during swing (mean)", m.get("during_mean"))
            add(e.name, f"{who} SUF after swing (mean)", m.get("after_mean"))
            add(e.name, f"{who} drop when the foot lifts", m.get("drop"), "> 0 (Fig. 6)")
            add(e.name, f"{who} swing foot force", m.get("swing_force"), 0.0)
            add(e.name, f"{who} swing foot max height", m.get("swing_max_height"), None, "m")
        c = e.metrics.get("comparison", {})
        add(e.name, "mean increase proposed vs baseline", c.get("increase_pct"), "> 0 (Fig. 6)", "%")
        add(e.name, "proposed >= baseline at every mesh point", c.get("dominates"), True, "")
    e = res.get("footstep")
    if e is not None and not isinstance(e, str):
        for who in [w for w in ("nominal", "baseline", "proposed", "exact-robust") if w in e.runs]:
            m = e.metrics.get(who, {})
            add(e.name, f"{who} SUF (final pose)", m.get("suf_final"), e.paper.get(who))
            add(e.name, f"{who} SUF (mean over the hold)", m.get("suf_hold_mean"), e.paper.get(who))
            add(e.name, f"{who} exact SUF (final pose)", m.get("exact_final"))
            add(e.name, f"{who} exact SUF (mean over the hold)", m.get("exact_hold_mean"))
            add(e.name, f"{who} largest foothold shift", m.get("foothold_shift_max"), None, "m")
            add(e.name, f"{who} support polygon area", m.get("support_area"), None, "m^2")
            add(e.name, f"{who} CoM distance from polygon centre", m.get("com_from_centre"), None, "m")
    e = res.get("pick_up")
    if e is not None and not isinstance(e, str):
        m = e.metrics
        add(e.name, "SUF mean, every leg", m.get("full_mean"))
        add(e.name, "SUF min, every leg", m.get("full_min"))
        for leg, lm in m.get("legs", {}).items():
            add(e.name, f"SUF mean, {leg} faulted", lm["mean"])
            add(e.name, f"decrease with {leg} faulted", lm["decrease_pct"], "> 0 (Fig. 5b)", "%")
            add(e.name, f"{leg} faulted never above every leg", lm["never_above_full"], True, "")
        add(e.name, "weakest leg (largest decrease)", m.get("weakest_leg"), None, "")
        x = m.get("executed")
        if x:
            add(e.name, "executed: done", x["done"], None, "")
            add(e.name, "executed: object's rise while held", x["lift_achieved_m"], None, "m")
            add(e.name, "planned rise", x["lift_planned_m"], None, "m")
        r = e.runs["baseline"]
        add(e.name, "iterations", r.iterations, None, "")
        add(e.name, "solve time", r.solve_s, None, "s")
        add(e.name, "EoM residual / mg (with the object's load)", r.checks.get("eom_rel"), None, "")
    e = res.get("gate_on_ramp")
    if e is not None and not isinstance(e, str):
        m, x = e.metrics, e.metrics["executed"]
        add(e.name, "incline under the feet", m["incline_deg"], None, "deg")
        add(e.name, "SUF mean (paper's)", m["suf_mean"])
        add(e.name, "SUF min (paper's)", m["suf_min"])
        add(e.name, "exact SUF mean", m["suf_exact_mean"])
        add(e.name, "exact SUF min", m["suf_exact_min"])
        add(e.name, "executed: done", x["done"], None, "")
        add(e.name, "executed: gate opened (hinge)", x["opened_deg"], ">= 60", "deg")
        add(e.name, "planned opening", x["planned_deg"], None, "deg")
        add(e.name, "executed: largest foot slip", x["foot_slip_max_m"], None, "m")
        r = e.runs["baseline"]
        add(e.name, "iterations", r.iterations, None, "")
        add(e.name, "solve time", r.solve_s, None, "s")
    e = res.get("rope_pull")
    if e is not None and not isinstance(e, str):
        for who in ("baseline", "proposed"):
            m = e.metrics.get(who, {})
            add(e.name, f"{who} SUF mean (after the grasp)", m.get("suf_mean"))
            add(e.name, f"{who} SUF mean, four feet down", m.get("support_mean"))
            add(e.name, f"{who} SUF mean, one foot in the air", m.get("swing_mean"))
            add(e.name, f"{who} steps with a dip below the support mean", m.get("dips_below_support_mean"),
                f"{len(e.extra.get('steps', []))} (Fig. 8)", "")
        c = e.metrics.get("comparison", {})
        add(e.name, "mean increase proposed vs baseline", c.get("increase_pct"), None, "%")
        add(e.name, "bucket lifted on the real robot", None, e.paper.get("lifted_kg"), "kg")
    e = res.get("bucket_weights")
    if e is not None and not isinstance(e, str):
        m = e.metrics
        add(e.name, "heaviest bucket lifted (same plan, executed)", m.get("heaviest_lifted_kg"),
            e.paper.get("lifted_kg"), "kg")
        add(e.name, "first failed bucket", m.get("failed_kg"), e.paper.get("failed_kg"), "kg")
        add(e.name, "how it failed (paper: the handle slipped)", m.get("failure"), None, "")
        for name, v in (m.get("predicted_heaviest_kg") or {}).items():
            add(e.name, f"heaviest lift predicted by {name}", v, None, "kg")
    return rows


def write_outputs(out: Path, res: dict, rate: float, wall_s: float) -> list[Path]:
    files = []
    (out / "trajectories").mkdir(exist_ok=True)
    for name, v in res.items():
        for e in (v if isinstance(v, list) else [v]):
            if isinstance(e, str):
                continue
            for lab, r in e.runs.items():
                if r.trajectory is not None:
                    r.trajectory.save(out / "trajectories" / f"{e.name}_{lab}.npz")
            if e.runs:
                files.append(_write_suf_csv(out / f"suf_{e.name}.csv", e))
    if isinstance(res.get("wheel_lever"), list):
        files.append(plot_wheel_lever(res["wheel_lever"], out / "fig4c_wheel_lever_suf.png"))
    for key, fn, path in (("pick_up", plot_pick_up, "fig5_pick_up_leg_faults.png"),
                          ("gate_on_ramp", plot_gate, "fig_gate_on_ramp_suf.png"),
                          ("contact_switching", plot_contact_switching, "fig6_contact_switching.png"),
                          ("rope_pull", plot_rope_pull, "fig8_rope_pull_suf.png"),
                          ("footstep", plot_footsteps, "fig10_footsteps.png"),
                          ("pushes", plot_pushes, "fig11_pushes.png")):
        if key in res and not isinstance(res[key], str):
            files.append(fn(res[key], out / path))
    rows = table_rows(res)
    with open(out / "results.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["experiment", "quantity", "ours", "paper", "unit"])
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    files.append(out / "results.csv")
    files.append(_write_markdown(out / "results.md", res, rows, rate, wall_s))
    with open(out / "results.json", "w") as f:
        json.dump(_json_summary(res, rate, wall_s), f, indent=1, default=_jd)
    files.append(out / "results.json")
    return files


def _jd(o):
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        return o.item()
    return str(o)


def _json_summary(res: dict, rate: float, wall_s: float) -> dict:
    out = {"rate_hz": rate, "wall_s": wall_s, "experiments": {}}
    for name, v in res.items():
        for e in (v if isinstance(v, list) else [v]):
            if isinstance(e, str):
                out["experiments"][name] = {"error": e}
                continue
            out["experiments"][e.name] = {"metrics": e.metrics, "paper": e.paper, "settings": e.settings,
                                          "extra": e.extra, "runs": {k: r.summary() for k, r in e.runs.items()},
                                          "suf": {k: r.suf_values.tolist() for k, r in e.runs.items()},
                                          "t": next(iter(e.runs.values())).t.tolist() if e.runs else []}
    return out


def _write_suf_csv(path: Path, e) -> Path:
    runs = [r for r in e.runs.values() if r.suf is not None]
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t"] + [f"suf_{r.label}" for r in runs] + [f"binding_{r.label}" for r in runs])
        if runs:
            for k in range(len(runs[0].t)):
                w.writerow([f"{runs[0].t[k]:.6g}"] + [f"{r.suf_values[k]:.4f}" for r in runs]
                           + [r.suf.binding[k] for r in runs])
    return path


def _write_markdown(path: Path, res: dict, rows: list[dict], rate: float, wall_s: float) -> Path:
    lines = ["# RoLoMa: the paper's experiments re-run", "",
             f"Transcription rate {rate:g} Hz; wall time {wall_s:.0f} s. SUF values are computed "
             "independently on every returned trajectory (conic NLP 2, `robustness.suf_profile`), at the "
             "gripper; the exact SUF (`exact_suf.exact_suf_profile`: the largest ball of forces resisted with "
             "any response, of which the paper's value is a lower bound) beside it. Paper: Ferrolho et al. 2023 (ANYmal B + Kinova, Knitro); ours: example-robot-data "
             "ANYmal B + Kinova j2s6s200, IPOPT.", ""]
    titles = {"turn_wheel": "Sec. 4.3.1 / Fig. 4c: turning the hand wheel",
              "pull_lever": "Sec. 4.3.2 / Fig. 4c: pulling the lever",
              "contact_switching": "Sec. 4.5 / Fig. 6: making and breaking contacts (right-hind foot lifted)",
              "footstep": "Sec. 5 / Fig. 9-10: contact location optimisation",
              "pick_up": "Sec. 3.4.3 / Fig. 5: picking an object up from the floor, and leg faults",
              "gate_on_ramp": "Sec. 4.1: pushing the gate open while standing on the ramp",
              "rope_pull": "Sec. 4.6 / Fig. 8: rope pull while stepping backwards (static crawl)",
              "pushes": "Fig. 11 analogue: simulated pushes against the PD controller's response, the exact and the paper's SUF"}
    by_exp: dict[str, list] = {}
    for r in rows:
        by_exp.setdefault(r["experiment"], []).append(r)
    for name, v in res.items():
        for e in (v if isinstance(v, list) else [v]):
            if isinstance(e, str):
                lines += [f"## {name}", "", "**failed**:", "", "```", e.strip()[-2000:], "```", ""]
                continue
            lines += [f"## {titles.get(e.name, e.name)}", ""]
            if e.name == "pushes":
                lines += push_table(e) + [""]
                continue
            if e.name == "bucket_weights":
                lines += weight_table(e) + [""]
            st = e.settings
            lines.append(f"Settings: start `{st.get('start')}`, SUF floor {st.get('floor')}, warm start "
                         f"{st.get('warm')}. Solver status: " +
                         ", ".join(f"{k} {r.status} ({r.iterations} it, {r.solve_s:.1f} s)" for k, r in e.runs.items()))
            lines += ["", "| quantity | ours | paper | unit |", "|---|---|---|---|"]
            for r in by_exp.get(e.name, []):
                q, u = r["quantity"], r["unit"]
                lines.append(f"| {q} | {_fmt(r['ours'], 1, u, q)} | {_fmt(r['paper'], 1, u, q)} | {u} |")
            if e.paper.get("claim"):
                lines += ["", f"Paper: {e.paper['claim']}."]
            lines.append("")
    path.write_text("\n".join(lines) + "\n")
    return path


def weight_table(e) -> list[str]:
    """Markdown lines: every trial of the incremental-weight test, then what the plan predicts."""
    m, st = e.metrics, e.settings
    lines = [f"One plan for a {m['planned_mass_kg']:g} kg bucket ({st['rate_hz']:g} Hz, start fixed), executed in the "
             f"simulator with the bucket {st['step_kg']:g} kg heavier each trial until it fails; a lift counts when the "
             f"bucket rose >= {100 * m['min_rise_ratio']:.0f} % of the planned {100 * m['planned_rise_m']:.1f} cm while "
             "held, without a fall. The simulator's gripper is a weld: the handle cannot slip out of it (the paper's "
             "failure at 5.1 kg), its largest force is given.", "",
             "| bucket [kg] | lifted | failure | rise [cm] | gripper lag [cm] | foot slip [cm] | base tilt [deg] | "
             "longest saturation [s] | weld force [N] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in e.extra["rows"]:
        lines.append(f"| {r['mass_kg']:.1f} | {'yes' if r['lifted'] else 'no'} | {r['failure']} | "
                     f"{100 * (r['lift_m'] or 0.0):.1f} | {100 * r['ee_lag_max_m']:.1f} | {100 * r['foot_slip_max_m']:.1f}"
                     f" | {r['base_tilt_max_deg']:.1f} | {r['saturation_longest_s']:.2f} | {r['weld_force_max_n']:.0f} |")
    lines += ["", f"What the plan predicts for the extra weight pulling along the rope (smallest over the pull): exact "
              f"capacity along the rope {m['exact_along_rope_min_n']:.1f} N, the PD-held robot's "
              f"{m['pd_along_rope_min_n']:.1f} N ({m['pd_along_rope_binding']}), paper's SUF {m['paper_suf_min_n']:.1f} N, "
              f"exact SUF {m['exact_suf_min_n']:.1f} N; the gripper gives {m['gripper_compliance_mm_per_n']:.2f} mm/N "
              "along the rope under the PD gains.", ""]
    return lines


def push_table(e) -> list[str]:
    """Markdown lines: every push trial, measured beside the predictions at the mesh point it starts from."""
    st = e.settings
    pr = st["protocol"]
    lines = [f"Force ramped at the gripper ({st['rates_n_per_s']['final']:g} N/s at the held final pose, "
             f"{st['rates_n_per_s']['mid']:g} N/s from mid-motion) through the 400 Hz controller until a foot slides "
             f"{pr['slip_threshold'] * 100:g} cm or lifts, the base tilts {pr['tilt_threshold_deg']:g} deg, or a joint "
             f"is at its torque limit for {pr['saturation_time']:g} s. 'exact along' = the largest force in the "
             "pushed direction that any admissible response resists; 'PD along' = the force at which the joint PD "
             "controller's own quasi-static response (its joints as springs, feet pinned) first lets a foot slip or "
             "lift or a joint saturate; the gripper's deviation measures the PD gains.",
             ]
    changes = {k[:-len(" change")]: v for k, v in e.metrics.items() if k.endswith(" change")}
    if changes:
        lines += ["", "Robust plans (NLP 3: paper's formulation 'proposed', exact-robust) against their baseline at the "
                  "held final pose, pushed in each plan's exact worst direction: which prediction moves with the "
                  "measured capacity.", "",
                  "| plan against baseline | measured | PD along | exact SUF | paper's SUF |", "|---|---|---|---|---|"]
        lines += [f"| {task} | {c['measured_n']:+.1f} % | {c['pd_along_n']:+.1f} % | {c['exact_suf_n']:+.1f} % | "
                  f"{c['paper_suf_n']:+.1f} % |" for task, c in changes.items()]
    lines += ["", "| plan | point | direction | measured [N] | failure | PD along [N] | PD binds | exact along [N] | "
              "exact SUF [N] | paper SUF [N] | measured / PD along | measured / exact along | measured / paper SUF | "
              "gripper moved [cm] |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]

    def ratio(a, b):
        return a / b if b > 0 else float("nan")

    for r in e.extra["rows"]:
        lines.append(f"| {r['plan']} | {r['point']} | {r['direction']} | {r['measured_n']:.1f} | {r['failure']} | "
                     f"{r['pd_along_n']:.1f} | {r['pd_binding']} | {r['exact_along_n']:.1f} | {r['exact_suf_n']:.1f} | "
                     f"{r['paper_suf_n']:.1f} | {ratio(r['measured_n'], r['pd_along_n']):.2f} | "
                     f"{ratio(r['measured_n'], r['exact_along_n']):.2f} | {ratio(r['measured_n'], r['paper_suf_n']):.2f} | "
                     f"{100 * r['ee_deviation_m']:.1f} |")
    return lines


def plot_pushes(e, path: Path) -> Path:
    """Per plan at its held final pose: measured capacity per direction beside what the PD controller's response
    and the exact capacity predict along it, with the exact and the paper's SUF as lines."""
    import numpy as np

    plt = _plt()
    rows = [r for r in e.extra["rows"] if r["point"] == "final"]
    plans = list(dict.fromkeys(r["plan"] for r in rows))
    ncol = min(3, max(1, len(plans)))
    nrow = -(-max(1, len(plans)) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.6 * ncol, 3.6 * nrow), squeeze=False)
    try:
        for ax in axes.ravel()[len(plans):]:
            ax.set_visible(False)
        for ax, plan in zip(axes.ravel(), plans):
            mine = [r for r in rows if r["plan"] == plan]
            x = np.arange(len(mine))
            ax.bar(x - 0.27, [r["measured_n"] for r in mine], 0.27, label="measured (simulated push)")
            ax.bar(x, [r["pd_along_n"] for r in mine], 0.27, label="PD controller's response, along the push",
                   alpha=0.7)
            ax.bar(x + 0.27, [r["exact_along_n"] for r in mine], 0.27, label="exact, along the push", alpha=0.6)
            ax.axhline(mine[0]["exact_suf_n"], color="C2", ls="--", label="exact SUF")
            ax.axhline(mine[0]["paper_suf_n"], color="C3", ls=":", label="paper's SUF")
            ax.set_xticks(x, [r["direction"] for r in mine], rotation=35, ha="right", fontsize=8)
            ax.set_title(f"{plan}, held final pose", fontsize=9)
            ax.set_ylabel("force at the gripper [N]")
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        fig.savefig(path, dpi=110)
    finally:
        plt.close(fig)
    return path


def plot_wheel_lever(exps: list, path: Path) -> Path:
    import numpy as np

    plt = _plt()
    fig, axes = plt.subplots(1, len(exps), figsize=(6.0 * len(exps), 3.8), squeeze=False)
    try:
        for ax, e in zip(axes[0], exps):
            r = e.runs.get("exact-robust")
            if r is not None and r.suf_exact is not None:
                ax.plot(r.t, r.exact_values, ":", color=COLORS["exact-robust"], lw=1.8,
                        label=f"exact-robust NLP 3, exact SUF (mean {np.mean(r.exact_values):.0f} N)")
            for who in ("baseline", "proposed"):
                r = e.runs[who]
                if r.suf is None:
                    continue
                m = e.metrics
                lab = f"{who} (ours: {m.get(who + '_min', math.nan):.0f}–{m.get(who + '_max', math.nan):.0f} N"
                lab += f"; paper {e.paper[who + '_min']:.0f}–{e.paper[who + '_max']:.0f} N)" if e.paper else ")"
                ax.plot(r.t, r.suf_values, color=COLORS[who], lw=2.0, label=lab)
                if r.suf_exact is not None:
                    ax.plot(r.t, r.exact_values, "--", color=COLORS[who], lw=1.4,
                            label=f"{who}, exact SUF (mean {np.mean(r.exact_values):.0f} N)")
                if e.paper:
                    ax.axhspan(e.paper[who + "_min"], e.paper[who + "_max"], color=COLORS[who], alpha=0.10)
            inc = e.metrics.get("increase_pct")
            ax.set_title(f"{e.name}: mean increase {_fmt(inc)} % (paper {_fmt(e.paper.get('increase_pct'), 0)} %)",
                         fontsize=10)
            ax.set_xlabel("time [s]")
            ax.set_ylabel("SUF [N]")
            ax.set_ylim(bottom=0.0)
            ax.grid(True, alpha=0.3)
            ax.legend(loc="lower right", fontsize=7)
        fig.suptitle("Fig. 4c: SUF over time, the paper's (solid) and the exact (dashed); shaded bands: the "
                     "paper's ranges", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


LEG_COLORS = {"LF": "tab:orange", "LH": "tab:green", "RF": "tab:red", "RH": "tab:purple"}


@contextlib.contextmanager
def _time_plot(path: Path, title: str, ylabel: str = "SUF at the gripper [N]", size=(7.5, 3.8)):
    """A plot over time [s]: yields its axes; then labels, a grid, the legend and the title, saved to `path`."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=size)
    try:
        yield ax
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax.set_title(title, fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)


def plot_pick_up(e, path: Path) -> Path:
    """Fig. 5b: the pick-up's SUF over time with every leg (solid) and with each leg faulted (dashed)."""
    t, m = e.extra["t"], e.metrics
    with _time_plot(path, "Fig. 5b: picking an object up; the SUF if a leg's torques and force were at their "
                          "limits") as ax:
        grasp = t[e.extra["grasp_knot"]]
        ax.axvline(grasp, color="0.5", lw=1.0, ls=":", label=f"grasp ({grasp:.1f} s)")
        ax.plot(t, e.runs["baseline"].suf_values, color=COLORS["baseline"], lw=2.0,
                label=f"every leg: mean {m['full_mean']:.0f} N")
        for leg, suf in e.extra["leg_suf"].items():
            ax.plot(t, suf, color=LEG_COLORS.get(leg), lw=1.5, ls="--",
                    label=f"{leg} faulted: {m['legs'][leg]['mean']:.0f} N (−{m['legs'][leg]['decrease_pct']:.0f} %)")
    return path


def plot_gate(e, path: Path) -> Path:
    """The gate push's SUF over time on the ramp: the paper's and the exact, the grasp marked."""
    r, m = e.runs["baseline"], e.metrics
    with _time_plot(path, f"The gate pushed open {m['executed']['opened_deg']:.0f}° standing on the "
                          f"{m['incline_deg']:.0f}° ramp (executed)") as ax:
        grasp = r.t[e.extra["grasp_knot"]]
        ax.axvline(grasp, color="0.5", lw=1.0, ls=":", label=f"grasp ({grasp:.1f} s)")
        ax.plot(r.t, r.suf_values, color=COLORS["baseline"], lw=2.0, label=f"paper's SUF: mean {m['suf_mean']:.0f} N")
        ax.plot(r.t, r.exact_values, color=COLORS["exact-robust"], lw=1.5, ls="--",
                label=f"exact SUF: mean {m['suf_exact_mean']:.0f} N")
    return path


def plot_contact_switching(e, path: Path) -> Path:
    with _time_plot(path, "Fig. 6: SUF while a foot breaks and makes contact (mean before → during → after)",
                    ylabel="SUF [N]") as ax:
        t0, t1 = e.extra["swing_time"]
        ax.axvspan(t0, t1, color="0.85", label=f"{e.extra['swing_foot']} foot in the air")
        for who in ("baseline", "proposed"):
            r = e.runs[who]
            if r.suf is not None:
                m = e.metrics.get(who, {})
                ax.plot(r.t, r.suf_values, color=COLORS[who], lw=2.0,
                        label=f"{who} ({'NLP 1' if who == 'baseline' else 'NLP 3'}): {m.get('before_mean', 0):.0f} → "
                              f"{m.get('during_mean', 0):.0f} → {m.get('after_mean', 0):.0f} N")
    return path


def plot_rope_pull(e, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.0, 3.8))
    try:
        for i, (a, b, leg) in enumerate(e.extra["step_times"]):
            ax.axvspan(a, b, color="0.85", label="a foot in the air" if i == 0 else None)
            ax.text(0.5 * (a + b), 2.0, leg, ha="center", va="bottom", fontsize=8)
        gt = e.extra.get("grasp_knot")
        for who in ("baseline", "proposed"):
            r = e.runs.get(who)
            if r is not None and r.suf is not None:
                ax.plot(r.t, r.suf_values, color=COLORS[who], lw=2.0 if who == "proposed" else 1.3,
                        ls="-" if who == "proposed" else "--", label=who)
        if gt is not None:
            r0 = next(iter(e.runs.values()))
            ax.axvline(r0.t[gt], color="k", lw=0.8, ls=":", label="handle grasped")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("SUF [N]")
        ax.set_ylim(bottom=0.0)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="lower right", fontsize=8)
        ax.set_title("Fig. 8: SUF of the rope pull with a static crawl gait (dips while stepping)", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


def plot_footsteps(e, path: Path) -> Path:
    import numpy as np

    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    try:
        for who in ("nominal", "baseline", "proposed"):
            d = e.extra.get(who)
            if d is None:
                continue
            c = FOOT_COLORS[who]
            poly = np.asarray(d["polygon"])
            closed = np.vstack([poly, poly[:1]])
            m = e.metrics.get(who, {})
            ax.plot(closed[:, 0], closed[:, 1], "-", color=c, lw=1.5)
            ax.plot(poly[:, 0], poly[:, 1], "o", color=c, ms=9, mfc="none", mew=2,
                    label=f"{who}: SUF {m.get('suf_final', math.nan):.0f} N (paper {e.paper.get(who, math.nan):.0f} N)")
            ax.plot(*d["com_xy"], "D", color=c, ms=8)
        g = np.asarray(e.extra["given_footholds"])[:, :2]
        box = e.settings.get("foothold_box", 0.15)
        for p in g:
            ax.add_patch(plt.Rectangle((p[0] - box, p[1] - box), 2 * box, 2 * box, fill=False, ls=":",
                                       color="0.6", lw=0.8))
        ax.plot([], [], "D", color="0.3", label="projected CoM")
        if e.extra.get("target") is not None:
            ax.plot(e.extra["target"][0], e.extra["target"][1], "*", color="k", ms=12,
                    label=f"gripper target (z = {e.extra['target'][2]:.2f} m)")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=8, bbox_to_anchor=(0.0, -0.12), ncol=1)
        ax.set_title("Fig. 10: feet, support polygons and projected CoM (dotted: foothold boxes)", fontsize=10)
        fig.tight_layout()
        fig.savefig(path, dpi=120)
    finally:
        plt.close(fig)
    return path


def main(argv=None) -> int:
    p = ArgumentParser(prog="roloma reproduce")
    sub = p.add_subparsers(dest="command", required=True)
    register(sub)
    args = p.parse_args(["reproduce"] + list(sys.argv[1:] if argv is None else argv))
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
