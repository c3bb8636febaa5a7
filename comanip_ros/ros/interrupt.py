"""Ctrl-C for an rclpy process: a KeyboardInterrupt before ``rclpy.init``, rclpy's shutdown after it.

rclpy's signal handler (installed by ``rclpy.init``) shuts the context down and then calls the
handler it found when it was installed. If that is Python's default, a Ctrl-C also raises
KeyboardInterrupt in the main thread, wherever it happens to be, and that includes a finaliser,
such as an rclpy logger's ``__del__`` during the spin or the shutdown. There Python prints the
exception as a traceback and carries on. This was seen in CI on a Ctrl-C to ``ros2 launch``'s
group, which reaches each node twice. The context's shutdown already ends the spin, so once rclpy
runs the Python handler does nothing.
"""

import signal


class InterruptUntilRclpyRuns:
    """Python's SIGINT handler for a node's process: raises KeyboardInterrupt until
    :meth:`rclpy_runs` is called, then does nothing (rclpy's own handler, which calls this one, has
    shut the context down by then)."""

    def __init__(self) -> None:
        self.raises = True

    def __call__(self, signum: int, frame: object) -> None:
        if self.raises:
            raise KeyboardInterrupt

    def rclpy_runs(self) -> None:
        """``rclpy.init`` has returned: from now on its shutdown ends the process's spin."""
        self.raises = False


def install() -> InterruptUntilRclpyRuns:
    """Install the handler as Python's SIGINT handler. Call it before ``rclpy.init``, which chains
    its own handler to the one it finds, then call :meth:`InterruptUntilRclpyRuns.rclpy_runs`."""
    handler = InterruptUntilRclpyRuns()
    signal.signal(signal.SIGINT, handler)
    return handler
