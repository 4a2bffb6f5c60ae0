"""The streamer's sample sender and its hot standby, without ROS traffic: a streaming thread that
stalls (as when the host stops its virtual CPU) is covered by the standby on the other CPU."""
import os
import time
from types import SimpleNamespace

from roloma_planner.host_latency import Witness, stream_gaps
from roloma_planner.ros.streamer import STANDBY_MARGIN_S, _SampleSender, _Standby

RATE = 400.0


class _Node:
    """What _SampleSender uses of the streamer node: a clock and the reference publisher."""

    def __init__(self):
        self.sent: list[tuple[int, float]] = []
        self.pub_ref = SimpleNamespace(publish=lambda m: self.sent.append((m.index, time.time())))

    def get_clock(self):
        return SimpleNamespace(now=lambda: SimpleNamespace(to_msg=time.time))


def _stream(stall_at: int, stall_s: float, n: int = 200, standby: bool = True):
    node = _Node()
    msgs = [SimpleNamespace(index=i, header=SimpleNamespace(stamp=None)) for i in range(n)]
    sender = _SampleSender(node, msgs, RATE)
    sb = _Standby(sender).start() if standby else None
    try:
        stalled = False
        while sender.next < n:                     # the streaming thread, as in Streamer._stream
            i = sender.send_due() - 1
            if i >= stall_at and not stalled:
                stalled = True
                time.sleep(stall_s)                # this thread cannot run
            delay = sender.deadline(sender.next) - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
    finally:
        if sb is not None:
            sb.stop()
    return node.sent, sender


def test_standby_covers_a_stalled_streaming_thread():
    affinity = os.sched_getaffinity(0)
    assert len(affinity) >= 2, "the standby needs a second CPU"
    with Witness() as w:        # a stall of the whole VM by the host (~2/min here) is not the standby's
        sent, sender = _stream(stall_at=50, stall_s=0.040)
        time.sleep(0.05)
        with w.lock:
            stalls = w.log.machine_stalls()
    assert [i for i, _ in sent] == list(range(200))            # every sample once, in order
    assert sender.by_standby >= 10, sender.by_standby           # 40 ms = 16 samples, most sent by the standby
    # without the standby the stall is one 40 ms gap; with it the longest is about period + margin
    timing = stream_gaps([t for _, t in sent], stalls)
    assert timing["worst_own_gap_ms"] < (1.0 / RATE + STANDBY_MARGIN_S + 0.010) * 1e3, timing
    assert os.sched_getaffinity(0) == affinity                   # the streaming thread is unpinned again


def test_without_standby_the_stall_is_a_gap():
    sent, sender = _stream(stall_at=50, stall_s=0.040, standby=False)
    gaps = [b - a for (_, a), (_, b) in zip(sent, sent[1:])]
    assert [i for i, _ in sent] == list(range(200)) and sender.by_standby == 0
    assert max(gaps) >= 0.040
