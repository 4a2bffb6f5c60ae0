"""Scheduling latency of this machine, and how much of it is the host's (no ROS).

Usage: roloma bench latency [--json] [-- --seconds 60]

Runs the host latency witness (`roloma_planner.system.host_latency`: a SCHED_FIFO 99 thread pinned to each
CPU, waking every 250 µs) for --seconds and prints per CPU its silent spans (wake-ups later than 0.5 ms,
adjacent ones joined) and the longest, and the *machine stalls* (every CPU silent at once: the
hypervisor paused or throttled the VM): their count, the worst and how many exceeded 10 ms, i.e. the
gaps any 400 Hz stream on this host shows whatever the software does. Run it idle, then beside a load,
to see whether latency is the guest's (per-CPU spans grow with load) or the host's (machine stalls).
"""
from __future__ import annotations

import time

from bench.calibration import emit
from roloma_planner.cli.args import ArgumentParser, description, positive_float


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.system.host_latency import Witness, merge

    p = ArgumentParser(prog="roloma bench latency", description=description(__doc__))
    p.add_argument("--json", action="store_true", help="one JSON object")
    p.add_argument("--seconds", type=positive_float, default=60.0, help="[s] how long to watch (default 60)")
    a = p.parse_args(argv)
    t0 = time.time()
    with Witness() as w:
        time.sleep(a.seconds)
        with w.lock:
            log = w.log
            stalls = log.machine_stalls()
            cpus = {c: [b - s for s, b in merge(v)] for c, v in log.silent.items()}
    minutes = (time.time() - t0) / 60.0
    durs = [b - s for s, b in stalls]
    out = {"benchmark": "latency", "seconds": a.seconds, "scheduling": log.scheduling, "cpus": log.cpus,
           "period_us": log.period_us, "threshold_us": log.threshold_us,
           "per_cpu": {str(c): {"silent_spans": len(d), "longest_ms": max(d, default=0.0) * 1e3}
                       for c, d in cpus.items()},
           "machine_stalls": len(durs), "machine_stall_worst_ms": max(durs, default=0.0) * 1e3,
           "machine_stalls_over_10ms": sum(d > 0.010 for d in durs),
           "machine_stalled_s": sum(durs), "machine_stalls_over_10ms_per_min": sum(d > 0.010 for d in durs) / minutes}
    if a.json:
        emit(out)
        return 0
    print(f"[bench latency] {a.seconds:.0f} s, witness {log.scheduling} on {log.cpus} CPUs, "
          f"{log.period_us} µs period, late = > {log.threshold_us} µs")
    for c, r in out["per_cpu"].items():
        print(f"[bench latency] CPU {c}: {r['silent_spans']} silent spans, the longest {r['longest_ms']:.2f} ms")
    print(f"[bench latency] machine stalls (every CPU late at once): {out['machine_stalls']}, worst "
          f"{out['machine_stall_worst_ms']:.1f} ms, {out['machine_stalls_over_10ms']} over 10 ms "
          f"({out['machine_stalls_over_10ms_per_min']:.1f}/min), {out['machine_stalled_s'] * 1e3:.0f} ms in all")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
