"""Test-session safety for every test under the repo (tests/ and pgde_ws/src/*/test), and the slow
marks of the tests in files that are being rewritten elsewhere.

ROS discovery must stay on this host, and each test session gets its own ROS domain so that
parallel sessions (or a user's own nodes) never see each other.  Set before any rclpy import.
"""

import os
import random

import pytest

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'PGDE_TEST_DOMAIN_ID' in os.environ:
    os.environ['ROS_DOMAIN_ID'] = os.environ['PGDE_TEST_DOMAIN_ID']
else:
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(40, 99))
os.environ.setdefault('PYTHONUNBUFFERED', '1')

# Tests over 10 s (pytest.ini's `slow`) in files rewritten on another branch while the marks were set: marked
# here so that those files did not change; with that rewrite they get @pytest.mark.slow like the others.
SLOW_ELSEWHERE = {
    'pgde_ws/src/pgde_evaluator/test/test_ppo.py::test_speed_bot_learns_to_walk_well_above_random',
    'pgde_ws/src/pgde_evaluator/test/test_open_loop.py::test_the_fitness_does_not_depend_on_the_cpus_vector_kernels',
}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.nodeid in SLOW_ELSEWHERE:
            item.add_marker(pytest.mark.slow)
