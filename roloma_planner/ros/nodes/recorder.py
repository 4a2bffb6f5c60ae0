"""The recorder: every topic of the running system to a rosbag2 folder with MCAP storage.

    python -m roloma_planner.ros.nodes.recorder OUT_DIR [--exclude REGEX ...]

Subscribes (raw CDR, no deserialisation) to every topic it discovers, re-checking twice a second;
latched (transient-local) topics are subscribed transient-local so their last message is recorded.
Output: OUT_DIR/metadata.yaml + OUT_DIR/OUT_DIR.mcap (zstd-compressed chunks), what `ros2 bag`,
Foxglove, rosbags and the mcap readers expect. Chunks are closed and flushed at least every second,
so a crash loses at most that; SIGINT/SIGTERM finalise the file (summary, metadata.yaml).
"""
from __future__ import annotations

import re
import signal
import sys
import time
from pathlib import Path

import rclpy
from roloma_planner.ros.runtime import GuardedNode, init_and_create
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.experimental import EventsExecutor
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from roloma_planner.system.processes import background, realtime_children
from roloma_planner.ros.bag import message_class, qos_to_bag, typestore


DRAIN = 100      # messages taken directly per executor callback (rclpy's dispatch costs ~0.1 ms each)


class Recorder(GuardedNode):
    def __init__(self, out: Path, exclude: list[str], flush_period: float = 1.0):
        super().__init__("roloma_recorder")
        self.ts = typestore()
        self.writer = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
        self.writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self.writer.open()
        self.exclude = [re.compile(e) for e in exclude]
        self.conns: dict[str, object] = {}
        self.subs = []
        self.count = 0
        self.create_timer(0.5, self.discover)
        self.create_timer(flush_period, self.flush)
        self.create_timer(1.0, self._diagnostics)
        self.discover()
        self.get_logger().info(f"recording to {out}")

    def discover(self) -> None:
        for topic, types in self.get_topic_names_and_types():
            if topic in self.conns or any(e.search(topic) for e in self.exclude):
                continue
            msgtype = types[0]
            if msgtype not in self.ts.fielddefs:
                self.get_logger().warn(f"not recording {topic}: unknown type {msgtype}")
                self.conns[topic] = None
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue    # only a subscriber so far: wait for a publisher to learn its QoS (latched?)
            latched = any(p.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in pubs)
            reliable = pubs and all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in pubs)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000,   # rides out a busy machine
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            # the publishers' QoS go into the bag's metadata (as rosbag2 does): replay restores latched topics
            conn = self.writer.add_connection(topic, msgtype, typestore=self.ts,
                                              offered_qos_profiles=[qos_to_bag(p.qos_profile) for p in pubs])
            self.conns[topic] = conn
            cls = message_class(msgtype)
            holder = []
            sub = self.create_subscription(cls, topic, lambda raw, c=conn, h=holder: self._write(c, raw, h[0]), qos,
                                           raw=True)
            holder.append(sub)
            self.subs.append(sub)
            self.get_logger().info(f"recording {topic} [{msgtype}]{' (latched)' if latched else ''}")

    def _write(self, conn, raw: bytes, sub) -> None:
        """Write `raw`, then drain what else is queued on `sub` (up to DRAIN): one executor dispatch per
        batch instead of per message, which is what lets the recorder catch up after a busy moment."""
        self.writer.write(conn, time.time_ns(), raw)
        self.count += 1
        for _ in range(DRAIN):
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, True)
            if taken is None:
                return
            self.writer.write(conn, time.time_ns(), taken[0])
            self.count += 1

    def _diagnostics(self) -> None:
        topics = sum(c is not None for c in self.conns.values())
        self.publish_diagnostics("recorder", "ok", f"{self.count} messages on {topics} topics",
                                 {"messages": self.count, "topics": topics})

    def flush(self) -> None:
        """Close the pending chunk and flush it to disk (rosbags only closes chunks at 1 MiB)."""
        storage = getattr(self.writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if chunk is not None and chunk.msgs:
            storage.close_chunk()
        bio = getattr(storage, "bio", None)
        if bio is not None:
            bio.flush()

    def close(self) -> None:
        self.writer.close()


def main(argv: list[str] | None = None) -> int:
    from roloma_planner.cli.args import ArgumentParser

    ap = ArgumentParser(prog=Path(sys.argv[0]).name or "recorder")
    ap.add_argument("out", help="rosbag2 folder to create (must not exist)")
    ap.add_argument("--exclude", nargs="*", default=[r"^/parameter_events$"],
                    help="topic regexes not to record (/rosout is recorded: node logs, restarts)")
    full = sys.argv if argv is None else [sys.argv[0], *argv]
    try:
        own = rclpy.utilities.remove_ros_args(full)[1:]
    except Exception as e:   # RCLInvalidROSArgsError: a malformed --ros-args section
        print(f"{ap.prog}: error: {str(e).splitlines()[0]}", file=sys.stderr)
        return 2
    args = ap.parse_args(own)
    out = Path(args.out)
    if out.exists():
        print(f"error: {out} exists", file=sys.stderr)
        return 2
    # background scheduling before rclpy starts its threads: the recorder may lag (deep reader queues),
    # the 400 Hz stream and the simulator may not
    how = background("nice", 10)
    with realtime_children(1):         # ... but its DDS threads are not pre-empted holding shared-memory locks
        rec = init_and_create(lambda: Recorder(out, args.exclude), full)
    rec.get_logger().info(f"scheduling: {how}")
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    # rclpy's events executor (C++): a message costs one callback, where the default executor rebuilt its wait set
    # in Python for every one (~1000 a second here: 0.56 of a core, beside the simulator it slowed)
    ex = EventsExecutor(context=rec.context)
    ex.add_node(rec)
    try:
        while not stop["flag"] and rclpy.ok():
            ex.spin_once(timeout_sec=0.05)
    finally:
        ex.remove_node(rec)
        ex.shutdown()
        rec.close()
        rec.get_logger().info(f"closed {out} ({rec.count} messages)")
        rec.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
