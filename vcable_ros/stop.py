"""One stop request per ROS process: SIGINT and SIGTERM set it, every spin loop checks it.

A Python handler that only sets an Event is installed before anything heavy is
imported, so a Ctrl-C that comes during the imports is not lost (a library
catching the KeyboardInterrupt it would otherwise raise swallowed it: seen here,
one start in four, interrupted in its first second, kept running), nor while the
nodes are being created, where rclpy's own handler can miss it.
"""

import signal
import threading

requested = threading.Event()


def _request(signum, frame):
    requested.set()


def install():
    """Route SIGINT and SIGTERM to `requested` (idempotent); returns it."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, _request)
    return requested
