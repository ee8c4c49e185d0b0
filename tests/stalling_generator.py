"""A generate_offspring server that takes a request and never answers (a generator that hangs
or dies mid-request).  Prints 'request' when one arrives, so a test can kill it right then."""

import sys
import time

import rclpy

from pgde_interfaces.srv import GenerateOffspring
from ros_testing import spin_node


def main():
    rclpy.init()
    node = rclpy.create_node('generator', namespace='/pgde')

    def stall(request, response):
        print(f'request generation {request.generation}', flush=True)
        time.sleep(3600)
        return response

    node.create_service(GenerateOffspring, 'generate_offspring', stall)
    spin_node(node, shutdown_timeout_s=1)


if __name__ == '__main__':
    sys.exit(main())
