"""QoS profiles shared by the nodes and their clients (one home; the topics' names are in config/system.yaml)."""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def latched(depth: int = 1) -> QoSProfile:
    """Reliable, transient-local, the last `depth` messages: a late subscriber gets them (ROS 1's latch)."""
    return QoSProfile(depth=depth, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_LAST)


LATCHED = latched(1)            # state and status topics: the newest message
LATCHED_OUTCOMES = latched(10)  # task outcomes: the last ten
