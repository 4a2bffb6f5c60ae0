"""`roloma replay LOG`: republish a recording with its original timing, render it, or analyse it.

- republish: every message as recorded (raw CDR, same topics and types), paced by the log times
  scaled by `--speed`, optionally only `--topics`;
- `--render OUT.mp4`: the recorded robot (joint states + odometry) and prop angles, offscreen;
- `--analyze [OUT.png]`: tracking error (reference vs joint states) and the SUF recomputed from the
  recorded whole-body trajectory, beside the recorded SUF profile and the mode timeline.
A recording cut short (no metadata.yaml) is recovered first (`bag.recover`).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from roloma_msgs_py.convert import time_from_msg
from roloma_planner.ros.bag import read_messages, recover
from roloma_planner.ros import names

T = names.topics()            # topic names: config/system.yaml


def _usable(log: Path) -> Path:
    if not (log / "metadata.yaml").is_file():
        fixed = log.with_name(log.name + "-recovered")
        if not fixed.exists():
            print(f"[replay] {log} has no metadata.yaml (cut short?): recovering whole chunks into {fixed}")
            recover(log, fixed)
        return fixed
    return log


def republish(log: Path, rate: float = 1.0, topics: list[str] | None = None, domain: int | None = None) -> int:
    """Publish every recorded message again with the recorded inter-message timing / rate."""
    from rosbags.highlevel import AnyReader

    from roloma_planner.ros.bag import message_class, replay_qos, typestore
    from roloma_planner.ros.client import init_context
    from roloma_planner.system.progress import Progress

    rclpy, ctx = init_context(domain)
    node = rclpy.create_node("roloma_replay", context=ctx)

    pubs = {}
    n = 0
    bar = Progress("replay")
    try:
        with AnyReader([log], default_typestore=typestore()) as reader:
            conns = [c for c in reader.connections if topics is None or c.topic in topics]
            for c in conns:        # latched, reliable as the recording's metadata says (offered QoS)
                qos = replay_qos(getattr(c.ext, "offered_qos_profiles", ()) or ())
                pubs[c.topic] = node.create_publisher(message_class(c.msgtype), c.topic, qos)
            deadline = time.monotonic() + 5.0          # discovery: wait for subscribers (recorders, nodes)
            while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
                time.sleep(0.05)
            time.sleep(0.2)
            t_log0, t_wall0 = None, time.perf_counter()
            span_s = max((reader.end_time - reader.start_time) * 1e-9, 1e-9)
            for conn, t, raw in reader.messages(connections=conns):
                if t_log0 is None:
                    t_log0 = t
                delay = t_wall0 + (t - t_log0) * 1e-9 / rate - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                pubs[conn.topic].publish(bytes(raw))   # serialized CDR, exactly as recorded
                n += 1
                if n % 200 == 0:
                    played_s = (t - reader.start_time) * 1e-9
                    bar.update("republishing", played_s / span_s, f"{played_s:.1f} of {span_s:.1f} s, {n} messages")
        bar.close()
        time.sleep(0.5)
        print(f"[replay] republished {n} messages from {log}")
        return 0
    finally:
        node.destroy_node()
        ctx.try_shutdown()


def motion_windows(log: Path, margin: float = 1.0) -> list[tuple[int, int]]:
    """Log-time windows [ns] of the autonomous (executed) motions, widened by `margin` [s]."""
    modes = [(t, m.data) for _, t, m in read_messages(log, [T.mode])]
    wins, start = [], None
    for t, mode in modes:
        if mode == "autonomous" and start is None:
            start = t
        elif mode != "autonomous" and start is not None:
            wins.append((start - int(margin * 1e9), t + int(margin * 1e9)))
            start = None
    if start is not None:
        wins.append((start - int(margin * 1e9), 2 ** 62))
    return wins


def _robot_states(log: Path, fps: float, windows: list[tuple[int, int]] | None = None):
    """(times [s], q (S, 25), prop angles per sample) sampled at fps from joint states + odometry,
    only inside `windows` (log times, ns) when given."""
    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    js, od, props = [], [], []
    for topic, t, m in read_messages(log, [T.joint_states, T.odom, T.prop_joints]):
        if topic == T.joint_states:
            idx = {n: i for i, n in enumerate(m.name)}
            js.append((t, np.array([m.position[idx[n]] for n in robot.joint_names])))
        elif topic == T.odom:
            p, o = m.pose.pose.position, m.pose.pose.orientation
            od.append((t, np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w])))
        else:
            props.append((t, dict(zip(m.name, m.position))))
    if not js or not od:
        raise ValueError(f"{log}: no /joint_states or /roloma/odom recorded")
    t0 = max(js[0][0], od[0][0])
    t1 = min(js[-1][0], od[-1][0])
    ts = np.arange(t0, t1, 1e9 / fps)
    if windows:
        keep = np.zeros(ts.shape, dtype=bool)
        for a, b in windows:
            keep |= (ts >= a) & (ts <= b)
        ts = ts[keep]
        if ts.size == 0:
            raise ValueError(f"{log}: no robot state inside the motion windows")
    jt = np.array([t for t, _ in js])
    ot = np.array([t for t, _ in od])
    pt = np.array([t for t, _ in props]) if props else np.zeros(0)
    qs, pa = [], []
    for t in ts:
        j = js[min(np.searchsorted(jt, t), len(js) - 1)][1]
        o = od[min(np.searchsorted(ot, t), len(od) - 1)][1]
        qs.append(np.concatenate([o, j]))
        pa.append(props[min(np.searchsorted(pt, t), len(props) - 1)][1] if props else {})
    return (ts - ts[0]) * 1e-9, np.array(qs), pa, ts


def _free_body_tracks(log: Path, model, infos) -> list[tuple[int, np.ndarray, np.ndarray, np.ndarray]]:
    """For each prop whose target site rides on a free body (a picked-up object): (its free joint's qpos address, log
    times [ns], body positions (n, 3), quaternions wxyz (n, 4)) from its recorded motion-capture pose."""
    import mujoco

    from roloma_sim.pin_mujoco import quat_wxyz_from_matrix, rotation_from_quat_xyzw

    tracks = []
    for info in infos:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, info.target_site)
        body = int(model.site_bodyid[sid])
        if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) not in info.free_bodies:
            continue
        ts, pos, quat = [], [], []
        for _, t, m in read_messages(log, [T.mocap.format(prop=info.name)]):
            p, o = m.pose.position, m.pose.orientation
            R = rotation_from_quat_xyzw(np.array([o.x, o.y, o.z, o.w]))
            ts.append(t)
            pos.append(np.array([p.x, p.y, p.z]) - R @ model.site_pos[sid])    # the site is on the body
            quat.append(quat_wxyz_from_matrix(R))
        if ts:
            tracks.append((int(model.jnt_qposadr[model.body_jntadr[body]]), np.array(ts), np.array(pos),
                           np.array(quat)))
    return tracks


def render(log: Path, out: Path, fps: float = 30.0, task: str | None = "turn_wheel",
           motions_only: bool = True, placements=None, speedup: float = 1.0) -> Path:
    """MP4 of the recorded motion with the props at their recorded angles (and a picked-up object at its recorded
    motion-capture pose); by default only the executed (autonomous) motions ±1 s, the whole log if it has none (or
    with motions_only=False). The props: `placements` (e.g. `roloma_sim.props.facility_layout`), else the default
    layout of `task`. speedup: played this many times faster than the log (a time-lapse of a long mission)."""
    import mujoco

    from roloma_planner.model.robot import load_robot
    from roloma_sim import props
    from roloma_sim.render import SceneRenderer, write_mp4
    from roloma_sim.scene import Scene

    windows = motion_windows(log) if motions_only else None
    ts, qs, pa, t_log = _robot_states(log, fps / max(float(speedup), 1e-9), windows or None)
    robot = load_robot()
    scene = Scene(robot, visual=True)          # the robot and the task's props: no simulator needed
    if placements is None:
        placements = props.default_layout(robot, task) if task is not None else []
    infos = props.build_props(scene, placements)
    scene.compile()
    adr = props.joint_qpos_addresses(scene.model, infos)
    tracks = _free_body_tracks(log, scene.model, infos)
    from roloma_planner.system.progress import Progress

    bar = Progress("replay")

    def frames(r):                              # rendered one at a time, encoded as they come (no frame list)
        for i, (q, angles) in enumerate(zip(qs, pa)):
            if i % 10 == 0:
                bar.update("rendering", i / max(1, len(qs)), f"frame {i}/{len(qs)}")
            scene.set_state(r.data, q, None, model=scene.model, forward=False)
            for name, val in angles.items():
                if name in adr:
                    r.data.qpos[adr[name]] = val
            for a, tt, pos, quat in tracks:
                k = min(int(np.searchsorted(tt, t_log[i])), len(tt) - 1)
                r.data.qpos[a:a + 3], r.data.qpos[a + 3:a + 7] = pos[k], quat[k]
            mujoco.mj_kinematics(scene.model, r.data)
            yield r.render_data(r.data)

    with SceneRenderer(scene, 640, 480) as r:
        n = write_mp4(frames(r), out, fps)
    bar.close()
    print(f"[replay] rendered {n} frames to {out}")
    return out


def sim_clock(log: Path) -> tuple[np.ndarray, np.ndarray]:
    """The recorded /clock: (log time [s, wall], sim time [s]) arrays."""
    wall, sim = [], []
    for _, t, m in read_messages(log, [T.clock]):
        wall.append(t * 1e-9)
        sim.append(time_from_msg(m.clock))
    return np.array(wall), np.array(sim)


def sim_pace(log: Path, window_s: float = 10.0, clock: tuple | None = None) -> dict:
    """How fast the simulator ran [simulated s per wall s], from the recorded /clock: over the whole log,
    during the planner's solves (its status 'planning'), and per `window_s` window (min, max). `clock`:
    `sim_clock(log)` if already read."""
    wall, sim = sim_clock(log) if clock is None else clock
    if wall.size < 2:
        return {"overall": None}
    rate = lambda a, b: float((np.interp(b, wall, sim) - np.interp(a, wall, sim)) / (b - a)) if b > a else None  # noqa: E731
    solves, since = [], None
    for _, t, m in read_messages(log, [T.planner_status]):
        state = json.loads(m.data).get("state")
        if state == "planning" and since is None:
            since = t * 1e-9
        elif state != "planning" and since is not None:
            solves.append((since, t * 1e-9))
            since = None
    solve_wall = sum(b - a for a, b in solves)
    solve_sim = sum(np.interp(b, wall, sim) - np.interp(a, wall, sim) for a, b in solves)
    edges = np.arange(wall[0], wall[-1], window_s)
    per = [rate(a, min(a + window_s, wall[-1])) for a in edges if min(a + window_s, wall[-1]) - a > 1.0]
    per = [r for r in per if r is not None]
    return {"overall": rate(wall[0], wall[-1]), "sim_s": float(sim[-1] - sim[0]), "wall_s": float(wall[-1] - wall[0]),
            "during_solves": float(solve_sim / solve_wall) if solve_wall > 0 else None,
            "solve_wall_s": float(solve_wall), "window_s": window_s,
            "window_min": min(per) if per else None, "window_max": max(per) if per else None}


def stream_timing(log: Path, clock: tuple | None = None
                  ) -> tuple[dict, dict[str, "np.ndarray"], dict[str, "np.ndarray"]]:
    """Per streamed trajectory: samples, their rate per simulated second (from the stamps: the sim time at
    which each applies), and their lead at the recorder: stamp minus the sim time at which the recorder
    received it (from the recorded /clock; > 0 = on time, it applies later). Also the wall-clock receive
    rate. Returns (timing, stamps per trajectory, (receipt log time [s], lead [s]) per trajectory). `clock`:
    `sim_clock(log)` if already read."""
    wall, sim = sim_clock(log) if clock is None else clock
    stamps: dict[str, list[float]] = {}
    received: dict[str, list[float]] = {}
    for _, t, m in read_messages(log, [T.reference]):
        stamps.setdefault(m.trajectory_id, []).append(time_from_msg(m.header.stamp))
        received.setdefault(m.trajectory_id, []).append(t * 1e-9)
    arrays = {tid: np.array(v) for tid, v in stamps.items()}
    leads = {}
    timing = {}
    for tid, st in arrays.items():
        rec = np.array(received[tid])
        lead = st - np.interp(rec, wall, sim) if wall.size > 1 else np.full(st.shape, np.nan)
        leads[tid] = np.stack([rec, lead])
        span = float(st[-1] - st[0]) if st.size > 1 else 0.0
        timing[tid] = {"samples": int(st.size), "rate_per_sim_s": (st.size - 1) / span if span > 0 else None,
                       "stamp_interval_max_ms": float(np.diff(st).max() * 1e3) if st.size > 1 else None,
                       "lead_min_s": float(np.nanmin(lead)), "lead_median_s": float(np.nanmedian(lead)),
                       "late_at_recorder": int(np.sum(lead < 0)),
                       "wall_receive_rate_hz": (rec.size - 1) / float(rec[-1] - rec[0]) if rec.size > 1 else None}
    return timing, arrays, leads


def analyze(log: Path, out: Path) -> dict:
    """Tracking error and recomputed SUF into a PNG report; returns the figures as a dict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from roloma_planner.model.robot import load_robot

    robot = load_robot()
    refs, js, modes, sufs, plans = _analysis_messages(log, robot)
    clock_wall, clock_sim = clock = sim_clock(log)
    timing, stamps, leads = stream_timing(log, clock)
    pace = sim_pace(log, clock=clock)
    report = {"n_references": len(refs), "modes": [m for _, m in modes], "stream_timing": timing,
              "sim_real_time_factor": pace}
    fig, axes = plt.subplots(4, 1, figsize=(9, 11.5))
    _plot_tracking_error(axes[1], refs, js, clock_sim, report)
    report["trajectories"] = _plot_suf(axes[0], robot, plans, sufs)
    t0 = clock_wall[0] if clock_wall.size else min([t * 1e-9 for t, _ in modes] or [0.0])
    t_end = clock_wall[-1] if clock_wall.size else t0 + 1.0
    _plot_modes(axes[2], modes, t0, t_end)
    _plot_pace(axes[3], clock, t0, pace, timing, leads)
    for ax in (axes[2], axes[3]):
        ax.set_xlim(0.0, max(t_end - t0, 1e-3))
    fig.suptitle(f"roloma replay report: {log.name}")
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    print(f"[replay] report {out}: {report}")
    return report


def _analysis_messages(log: Path, robot) -> tuple[list, list, list, list, list]:
    """The log's messages for the report: references (stamp [sim s], trajectory id, joint positions),
    joint states (stamp [sim s], positions in `robot.joint_names` order), modes (log time [ns], mode),
    recorded SUF profiles and planned trajectories."""
    refs, js, modes, sufs, plans = [], [], [], [], []
    for topic, t, m in read_messages(log, [T.reference, T.joint_states, T.mode,
                                           T.suf, T.whole_body_trajectory]):
        if topic == T.reference:      # stamp: the sim time at which it applies
            refs.append((time_from_msg(m.header.stamp), m.trajectory_id, np.array(m.position)))
        elif topic == T.joint_states:        # stamp: the sim time of the measurement
            idx = {n: i for i, n in enumerate(m.name)}
            js.append((time_from_msg(m.header.stamp),
                       np.array([m.position[idx[n]] for n in robot.joint_names])))
        elif topic == T.mode:
            modes.append((t, m.data))
        elif topic == T.suf:
            sufs.append(m)
        else:
            plans.append(m)
    return refs, js, modes, sufs, plans


def _plot_tracking_error(ax, refs: list, js: list, clock_sim: np.ndarray, report: dict) -> None:
    """Max joint tracking error [deg] over sim time, one line per trajectory; its max and median [rad]
    go to `report`."""
    if refs and js:
        # the reference in force at each measured state, matched in sim time (the stamps of both)
        jt = np.array([t for t, _ in js])
        err, err_t, err_tid = [], [], []
        for t, tid, qr in refs:
            i = int(np.searchsorted(jt, t))
            if i < len(js) and abs(jt[i] - t) <= 0.003:
                err.append(np.abs(js[i][1] - qr).max())
                err_t.append(t)
                err_tid.append(tid)
        err = np.array(err) if err else np.zeros(1)
        report["tracking_error_max_rad"] = float(err.max())
        report["tracking_error_median_rad"] = float(np.median(err))
        tids = np.array(err_tid)
        sim0 = clock_sim[0] if clock_sim.size else 0.0
        tr = np.array(err_t) - sim0
        for tid in dict.fromkeys(tids):                # one line per trajectory, none across the pause
            ax.plot(tr[tids == tid], np.degrees(err[tids == tid]), lw=0.8)
    ax.set_ylabel("max joint tracking error [deg]")
    ax.set_xlabel("sim time [s]")


def _plot_suf(ax, robot, plans: list, sufs: list) -> list[dict]:
    """The SUF [N] of each planned trajectory, the paper's and the exact, recomputed and (dashed) as recorded;
    returns one entry per trajectory (min / mean of both, max differences to the recorded profiles)."""
    from roloma_msgs_py.convert import trajectory_from_msg
    from roloma_planner.nlp.exact_suf import exact_suf_profile
    from roloma_planner.nlp.robustness import suf_profile

    entries = []
    for m in plans:
        traj = trajectory_from_msg(m)
        s = suf_profile(robot, traj)
        exact = exact_suf_profile(robot, traj).suf
        rec = next((p for p in sufs if p.trajectory_id == m.trajectory_id), None)
        entry = {"trajectory_id": m.trajectory_id, "task": m.task, "suf_min": s.suf_min, "suf_mean": s.suf_mean,
                 "suf_exact_min": float(exact.min()), "suf_exact_mean": float(exact.mean())}
        if rec is not None:
            entry["recorded_suf_max_diff"] = float(np.abs(np.array(rec.suf) - s.suf).max())
            if len(rec.suf_exact) == len(exact):
                entry["recorded_suf_exact_max_diff"] = float(np.abs(np.asarray(rec.suf_exact) - exact).max())
        entries.append(entry)
        line, = ax.plot(s.t, s.suf, label=f"{m.task} {m.trajectory_id} (recomputed)")
        ax.plot(s.t, exact, ":", color=line.get_color(), label=f"{m.task} exact (recomputed)")
        if rec is not None:
            ax.plot(rec.time, rec.suf, "--", label=f"{m.task} (recorded)")
    ax.set_ylabel("SUF [N]")
    ax.set_xlabel("time in trajectory [s]")
    if plans:
        ax.legend(fontsize=8)
    return entries


def _plot_modes(ax, modes: list, t0: float, t_end: float) -> None:
    """Teleop / autonomous over log time [s] from `t0`; the last mode holds to `t_end`."""
    if modes:
        tm = [t * 1e-9 - t0 for t, _ in modes] + [t_end - t0]     # the last mode holds to the end
        level = [1 if m == "autonomous" else 0 for _, m in modes]
        ax.step(tm, level + level[-1:], where="post")
    ax.set_yticks([0, 1], ["teleop", "autonomous"])
    ax.set_xlabel("log time [s]")


def _plot_pace(ax, clock: tuple[np.ndarray, np.ndarray], t0: float, pace: dict, timing: dict,
               leads: dict) -> None:
    """How fast the simulator ran (1 s windows of log time), and each reference's lead [sim s] over the
    sim clock at the recorder."""
    clock_wall, clock_sim = clock
    if clock_wall.size > 2:
        edges = np.arange(clock_wall[0], clock_wall[-1], 1.0)
        rtf = [(np.interp(e + 1.0, clock_wall, clock_sim) - np.interp(e, clock_wall, clock_sim)) for e in edges]
        ax.step(edges - t0, rtf, where="post", color="k", lw=0.8,
                label=f"simulated s per wall s (overall {pace['overall']:.2f})")
    for tid, (rec, lead) in leads.items():
        ax.plot(rec - t0, lead, ".", ms=2, label=f"{tid}: lead of the samples [sim s], min "
                                                f"{timing[tid]['lead_min_s'] * 1e3:.0f} ms")
    ax.axhline(0.0, color="tab:red", lw=0.6, ls="--")
    ax.set_ylabel("real-time factor / lead [s]")
    ax.set_xlabel("log time [s]")
    ax.legend(fontsize=8)


def main(args) -> int:
    log = Path(args.log)
    if not log.is_dir():
        print(f"error: {log} is not a rosbag2 folder", file=sys.stderr)
        return 2
    try:
        log = _usable(log)
        if args.render:
            render(log, Path(args.render), motions_only=not getattr(args, "all", False))
        if args.analyze:
            analyze(log, Path(args.analyze))
        if args.publish or not (args.render or args.analyze):
            return republish(log, args.speed, args.topics)
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0
