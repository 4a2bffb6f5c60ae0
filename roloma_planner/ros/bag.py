"""rosbag2 (MCAP storage) helpers shared by the recorder, the replay and the tests.

`typestore()` knows the ROS 2 Jazzy interfaces plus roloma_msgs (read from the installed .msg files),
so recordings decode with rosbags alone; the message definitions are stored in the MCAP schemas, so
Foxglove and the `mcap` readers decode them too.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import Iterator

from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def _roloma_msg_dir() -> Path:
    import roloma_msgs

    # <prefix>/lib/python3.11/site-packages/roloma_msgs -> <prefix>/share/roloma_msgs/msg
    pkg = Path(roloma_msgs.__file__).resolve().parent
    for base in [pkg.parents[3] if len(pkg.parents) > 3 else pkg, *pkg.parents]:
        d = base / "share" / "roloma_msgs" / "msg"
        if d.is_dir():
            return d
    raise FileNotFoundError("roloma_msgs .msg files not found (run make install)")


@lru_cache(maxsize=1)
def typestore():
    """The Jazzy typestore extended with roloma_msgs."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for f in sorted(_roloma_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"roloma_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


def read_messages(bag: str | Path, topics: list[str] | None = None) -> Iterator[tuple[str, int, object]]:
    """Yield (topic, log time [ns], deserialised message) in time order from a rosbag2 folder."""
    from rosbags.highlevel import AnyReader

    ts = typestore()
    with AnyReader([Path(bag)], default_typestore=ts) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t, raw in reader.messages(connections=conns):
            yield conn.topic, t, reader.deserialize(raw, conn.msgtype)


def topic_types(bag: str | Path) -> dict[str, str]:
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(bag)], default_typestore=typestore()) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def recover(bag: str | Path, out: str | Path | None = None) -> Path:
    """Rebuild a complete rosbag2 folder from a recording cut short (no metadata.yaml or summary):
    every whole chunk of the .mcap is kept. Returns the new folder (default `<bag>-recovered`)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

    bag = Path(bag)
    mcaps = sorted(bag.glob("*.mcap"))
    if not mcaps:
        raise FileNotFoundError(f"no .mcap file in {bag}")
    out = Path(out) if out is not None else bag.with_name(bag.name + "-recovered")
    schemas, channels, msgs = {}, {}, []
    with open(mcaps[0], "rb") as f:
        try:
            for rec in StreamReader(f, skip_magic=False, emit_chunks=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    msgs.append(rec)
                elif isinstance(rec, Chunk):
                    pass
        except (McapError, EOFError, ValueError, Exception):   # truncated tail: keep what was read
            pass
    w = Writer(out, version=9, storage_plugin=StoragePlugin.MCAP)
    w.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    ts = typestore()
    with w:
        conns = {cid: w.add_connection(ch.topic, schemas[ch.schema_id].name, typestore=ts)
                 for cid, ch in channels.items() if ch.schema_id in schemas}
        for m in sorted(msgs, key=lambda m: m.log_time):
            if m.channel_id in conns:
                w.write(conns[m.channel_id], m.log_time, m.data)
    return out


def message_class(msgtype: str):
    """The rclpy message class of a type name 'pkg/msg/Name' (as recorded in a bag)."""
    pkg, kind, name = msgtype.split("/")
    mod = __import__(f"{pkg}.{kind}", fromlist=[name])
    return getattr(mod, name)


def qos_to_bag(profile):
    """An rclpy QoSProfile as rosbag2 metadata's `offered_qos_profiles` entry (rosbags `Qos`)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime

    never = QosTime(0x7FFFFFFF, 0xFFFFFFFF)      # rosbag2's "infinite" duration
    return Qos(
        history={HistoryPolicy.KEEP_LAST: QosHistory.KEEP_LAST,
                 HistoryPolicy.KEEP_ALL: QosHistory.KEEP_ALL}.get(profile.history, QosHistory.UNKNOWN),
        depth=int(profile.depth),
        reliability={ReliabilityPolicy.RELIABLE: QosReliability.RELIABLE,
                     ReliabilityPolicy.BEST_EFFORT: QosReliability.BEST_EFFORT}.get(profile.reliability,
                                                                                    QosReliability.UNKNOWN),
        durability={DurabilityPolicy.TRANSIENT_LOCAL: QosDurability.TRANSIENT_LOCAL,
                    DurabilityPolicy.VOLATILE: QosDurability.VOLATILE}.get(profile.durability, QosDurability.UNKNOWN),
        deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC, liveliness_lease_duration=never,
        avoid_ros_namespace_conventions=False)


def replay_qos(offered, depth: int = 100):
    """The rclpy QoSProfile to republish a recorded topic with: transient local (latched) if any recorded
    publisher was, reliable unless one was best effort; from the bag's `offered_qos_profiles`."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosDurability, QosReliability

    latched = any(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)
    best_effort = any(q.reliability == QosReliability.BEST_EFFORT for q in offered)
    return QoSProfile(depth=depth,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
                      reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE)
