"""A minimal peer for the contract test: echoes every PGDE interface type across processes.

topic  /pgde_test/batch_in (MorphologyBatch) -> republished on /pgde_test/batch_out
service /pgde_test/generate_offspring: returns `count` copies of the first evaluated body
action  /pgde_test/evaluate: two feedback messages, then an Evaluation of the goal's body
"""

import sys
import time

import rclpy
from rclpy.action import ActionServer
from rclpy.node import Node

from pgde_interfaces.action import EvaluateMorphology
from pgde_interfaces.msg import MorphologyBatch
from pgde_interfaces.srv import GenerateOffspring
from ros_testing import spin_node


class Peer(Node):
    def __init__(self):
        super().__init__('peer', namespace='/pgde_test')
        self.pub = self.create_publisher(MorphologyBatch, 'batch_out', 10)
        self.create_subscription(MorphologyBatch, 'batch_in', self.pub.publish, 10)
        self.create_service(GenerateOffspring, 'generate_offspring', self.generate)
        ActionServer(self, EvaluateMorphology, 'evaluate', self.evaluate)

    def generate(self, request, response):
        response.ok = bool(request.evaluated)
        response.bodies = [request.evaluated[0]] * request.count if request.evaluated else []
        response.preference = [0.5] * len(response.bodies)
        response.confidence = [0.0] * len(response.bodies)
        return response

    def evaluate(self, goal_handle):
        for i in (1, 2):
            fb = EvaluateMorphology.Feedback(progress=i / 2.0, steps_done=i * 10, mean_return=float(i))
            goal_handle.publish_feedback(fb)
            time.sleep(0.05)
        goal_handle.succeed()
        result = EvaluateMorphology.Result()
        result.evaluation.body = goal_handle.request.body
        result.evaluation.task = goal_handle.request.task
        result.evaluation.fitness = float(sum(goal_handle.request.body.voxels))
        result.evaluation.ok = True
        result.evaluation.seed = goal_handle.request.seed
        result.evaluation.evaluator = self.get_fully_qualified_name()
        return result


def main():
    rclpy.init()
    node = Peer()
    print('peer ready', flush=True)
    spin_node(node)
    return 0


if __name__ == '__main__':
    sys.exit(main())
