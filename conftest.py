"""Test-session safety for every test under the repo (tests/ and pgde_ws/src/*/test).

ROS discovery must stay on this host, and each test session gets its own ROS domain so that
parallel sessions (or a user's own nodes) never see each other.  Set before any rclpy import.
"""

import os
import random

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
if 'PGDE_TEST_DOMAIN_ID' in os.environ:
    os.environ['ROS_DOMAIN_ID'] = os.environ['PGDE_TEST_DOMAIN_ID']
else:
    os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(40, 99))
os.environ.setdefault('PYTHONUNBUFFERED', '1')
