"""Shared test set-up: a ROS domain of our own, loopback discovery, rclpy helpers."""

import os
import random

from domain_coordinator import domain_id
import pytest

_selector_start = random.randrange(100)


def _selector():
    # Start at a random domain so that concurrent test runs rarely probe the same ids.
    global _selector_start
    _selector_start += 1
    return _selector_start % 100 + 1


@pytest.fixture(scope='session', autouse=True)
def ros_domain():
    """Give this test run its own ROS_DOMAIN_ID, reserved for the session; loopback only."""
    with domain_id(_selector) as domain:
        os.environ['ROS_DOMAIN_ID'] = str(domain)
        os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
        yield domain


@pytest.fixture
def rclpy_context(ros_domain):
    """Yield an initialised rclpy context for in-process nodes, shut down afterwards."""
    import rclpy
    context = rclpy.context.Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)
