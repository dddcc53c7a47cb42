"""Shared test set-up.  Runs at import time, before any test module imports rclpy:
DDS stays on loopback and each pytest session gets its own domain, so parallel
sessions (and other users on the machine) never see each other's graphs.
A caller that sets ROS_DOMAIN_ID keeps it."""

import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
