"""One stop request per ROS process: SIGINT and SIGTERM set it, every spin loop checks it.

The handler is installed before anything heavy is imported, and replaces whatever
the process inherited: a node started in the background by a shell script
(`ik_node &`) inherits SIGINT ignored, so Python installs no handler of its own and
a Ctrl-C or `kill -INT` during the imports was lost, the node running on until
SIGKILL; and rclpy's own handler, installed later, is not needed at all.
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
