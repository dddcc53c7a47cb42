"""Shared test set-up.  Runs at import time, before any test module imports rclpy:
DDS stays on loopback and each pytest session gets its own domain, so parallel
sessions (and other users on the machine) never see each other's graphs: each claims
a domain no other session holds (_claim_domain).  A caller that sets ROS_DOMAIN_ID keeps it.

Helpers live in test/support/ (ros.py, bags.py, package_files.py, reference_model.py,
finite_differences.py, rounding.py, spans.py, mechanisms.py, dispatch.py, processes.py);
pytest.ini puts test/ on sys.path so tests import them as `support.<module>`.  The report's
header names the SIMD kernels numpy and OpenBLAS run (support.dispatch): the numeric
tolerances are derived to hold on every path, and a failure report should say which one it
was.
"""

import fcntl
import os
import tempfile
from pathlib import Path

import pytest

# Domains 1..100 are the test sessions'; ad-hoc scripts take others.
SESSION_DOMAINS = range(1, 101)


def _claim_domain():
    """A domain no other test session on this machine holds, held (a lock file) until this
    one exits: sessions run side by side (worktrees, `make test-busy` beside a check) and
    two on one domain see each other's nodes (an ik_node answering for another)."""
    start = os.getpid() % len(SESSION_DOMAINS)
    for k in range(len(SESSION_DOMAINS)):
        domain = SESSION_DOMAINS[(start + k) % len(SESSION_DOMAINS)]
        lock = open(Path(tempfile.gettempdir()) / f'vcable_ros-domain-{domain}.lock', 'w')
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain, lock
    raise RuntimeError(f'every ROS domain in {SESSION_DOMAINS} is held by a test session')


os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'ROS_DOMAIN_ID' not in os.environ:
    _domain, _domain_lock = _claim_domain()
    os.environ['ROS_DOMAIN_ID'] = str(_domain)


def pytest_report_header(config):
    from support.dispatch import describe

    return describe()


@pytest.fixture
def session():
    """A private rclpy Context with an executor (support.ros.RosSession), closed after."""
    from support.ros import RosSession

    ros = RosSession()
    yield ros
    ros.close()
