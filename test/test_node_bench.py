"""The node benchmarks' own parts that must end (they drive real rclpy executors): a bounded run
is what makes their numbers usable. Skipped without ROS 2 (see rosnode.py)."""

from __future__ import annotations

import sys
import threading

from rosnode import ROOT  # noqa: I100 - skips first

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402


def test_an_end_to_end_pass_ends_when_the_executor_has_nothing_to_wake_it():
    """``bench_node --breakdown``'s end-to-end step spins the comanip node's executor, which its
    inputs never wake (the node's input loop takes them): a pass of 0.3 s returns in about that time
    (an unbounded spin_once() waited for ever)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        from node_breakdown import _spin_fed
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_quiet", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    done = {}
    thread = threading.Thread(target=lambda: done.setdefault("result", _spin_fed(executor.spin_once, [(lambda: None, 100.0)], lambda: 0,
                                                                                 0.3)), daemon=True)
    try:
        thread.start()
        thread.join(10.0)
        assert "result" in done, "an end-to-end pass of 0.3 s did not end within 10 s"
        assert done["result"][2] == 0
    finally:
        rclpy.try_shutdown(context=context)  # (wakes a hung spin: its wait set's context is gone)
        thread.join(5.0)
        executor.shutdown(0.0)
        node.destroy_node()
