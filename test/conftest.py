"""Shared fixtures: an isolated ROS domain with subprocess nodes and an in-process listener."""

import pytest

from rlslm_ros.testing.ros_testing import Listener, Processes, private_context, random_domain, ros_env


@pytest.fixture
def ros(tmp_path):
    """(processes, listener) on a fresh random ROS_DOMAIN_ID; everything is stopped afterwards."""
    domain = random_domain()
    procs = Processes(tmp_path, ros_env(domain))
    listener = Listener(domain)
    try:
        yield procs, listener
    finally:
        procs.stop_all()
        listener.close()


@pytest.fixture
def context():
    """An rclpy context of its own for in-process nodes (rlslm_ros.testing.ros_testing.InProcess)."""
    with private_context() as ctx:
        yield ctx
