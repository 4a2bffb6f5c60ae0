"""The planner's executor (`runtime.PooledExecutor`): a ready callback goes to the thread pool once. rclpy 7.1's
MultiThreadedExecutor submits it again on every turn of its loop until a pool thread starts it: with the pool
busy, its loop spins (the planner spent 0.9 of a core idle there)."""
import threading
import time

import pytest

pytestmark = [pytest.mark.timeout(60),
              pytest.mark.filterwarnings("ignore:MultiThreadedExecutor is used with a single thread")]


def _run(executor_cls, ctx) -> dict:
    """One pool thread (on purpose), held 0.5 s by a first callback while a message for a second subscription waits: how many
    times the executor handed work to its pool in that time, and what the callbacks saw."""
    import rclpy
    from rclpy.callback_groups import ReentrantCallbackGroup
    from std_msgs.msg import String

    node = rclpy.create_node(f"pool_probe_{executor_cls.__name__.lower()}", context=ctx)
    got, blocked = [], threading.Event()

    def hold(_msg):
        blocked.set()
        time.sleep(0.5)

    group = ReentrantCallbackGroup()
    node.create_subscription(String, "/pool_probe/hold", hold, 10, callback_group=group)
    node.create_subscription(String, "/pool_probe/data", lambda m: got.append((m.data, blocked.is_set())), 10,
                             callback_group=group)
    pub_hold = node.create_publisher(String, "/pool_probe/hold", 10)
    pub_data = node.create_publisher(String, "/pool_probe/data", 10)
    ex = executor_cls(num_threads=1, context=ctx)
    ex.add_node(node)
    submits = {"n": 0}
    submit = ex._executor.submit

    def counting_submit(*a, **kw):
        submits["n"] += 1
        return submit(*a, **kw)

    ex._executor.submit = counting_submit
    th = threading.Thread(target=ex.spin, daemon=True)
    th.start()
    try:
        deadline = time.monotonic() + 10.0
        while pub_hold.get_subscription_count() < 1 or pub_data.get_subscription_count() < 1:
            assert time.monotonic() < deadline, "the probe's subscriptions never matched"
            time.sleep(0.01)
        pub_hold.publish(String(data="hold"))
        assert blocked.wait(10.0)
        n0 = submits["n"]
        pub_data.publish(String(data="x"))
        deadline = time.monotonic() + 10.0
        while not got and time.monotonic() < deadline:
            time.sleep(0.01)
        return {"submits_while_held": submits["n"] - n0, "got": list(got)}
    finally:
        ex.shutdown()
        th.join(5.0)
        node.destroy_node()


def test_a_waiting_callback_is_submitted_once(rclpy_context):
    from rclpy.executors import MultiThreadedExecutor

    from roloma_planner.ros.runtime import PooledExecutor

    ours = _run(PooledExecutor, rclpy_context)
    assert ours["got"] == [("x", True)], ours                 # delivered once, after the pool thread was free
    assert ours["submits_while_held"] <= 2, ours              # the message's task, once (+ at most a duplicate)
    # the same with rclpy's own executor: the task is submitted again and again while the pool is busy (what
    # this executor exists for; if rclpy fixes it, this line says so)
    stock = _run(MultiThreadedExecutor, rclpy_context)
    assert stock["got"] == [("x", True)], stock
    print(f"submissions while the pool was held 0.5 s: PooledExecutor {ours['submits_while_held']}, "
          f"rclpy MultiThreadedExecutor {stock['submits_while_held']}")
    assert stock["submits_while_held"] > 20, stock
