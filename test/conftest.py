"""Shared test set-up.  Runs at import time, before any test module imports rclpy:
DDS stays on loopback and each pytest session gets its own domain, so parallel
sessions (and other users on the machine) never see each other's graphs.
A caller that sets ROS_DOMAIN_ID keeps it.

Helpers live in test/support/ (ros.py, bags.py, package_files.py, reference_model.py,
finite_differences.py, rounding.py, spans.py, mechanisms.py, dispatch.py, processes.py);
pytest.ini puts test/ on sys.path so tests import them as `support.<module>`.  The report's
header names the SIMD kernels numpy and OpenBLAS run (support.dispatch): the numeric
tolerances are derived to hold on every path, and a failure report should say which one it
was.
"""

import os

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))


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
