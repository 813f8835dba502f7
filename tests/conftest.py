"""Shared test set-up: a ROS domain of our own, loopback discovery, rclpy helpers."""

import os
import random

from domain_coordinator import domain_id
from hypothesis import settings
import pytest

# Property tests draw the same examples on every run, so CI is repeatable;
# HYPOTHESIS_PROFILE=explore draws fresh ones, many more, to look for new failures.
settings.register_profile('ci', derandomize=True)
settings.register_profile('explore', max_examples=2000)
settings.load_profile(os.environ.get('HYPOTHESIS_PROFILE', 'ci'))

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


@pytest.fixture(scope='session')
def field_cache(tmp_path_factory):
    """Return a closest-point field cache shared by the tests: each geometry built once."""
    return tmp_path_factory.mktemp('fields')
