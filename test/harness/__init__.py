"""The harness that runs ``comanip_node`` for real under ROS 2, shared by the node tests and the node
benchmarks: start the node's process and stop it (``process``), talk to it from a probe node
(``probe``), feed it a Talos joint-state stream (``talos``).

``process`` and ``talos`` import neither rclpy nor pytest (a benchmark's main process only starts
other processes); ``probe`` needs rclpy. The tests reach it through ``rosnode.py``, which skips them
(or fails them, with ``COMANIP_REQUIRE_ROS=1``) where ROS 2 is missing; the benchmarks put ``test/``
on ``sys.path`` (``benchmarks/bench_node.py``).
"""
