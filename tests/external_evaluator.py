"""An evaluator written from the PGDE interfaces alone (no PGDE package but pgde_interfaces).

It shows what a user's own evaluator must do: serve EvaluateMorphology under any name, send
feedback, and answer with an Evaluation.  Its "fitness" is a made-up deterministic score (number
of actuator voxels plus a tenth of the rigid ones); it sleeps `delay` seconds per goal so that
fault tests can kill it mid-goal.

    python external_evaluator.py <node_name> [delay_s]
"""

import sys
import time

import rclpy
from rclpy.action import ActionServer, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node

from pgde_interfaces.action import EvaluateMorphology


class ExternalEvaluator(Node):
    def __init__(self, name, delay):
        super().__init__(name, namespace='/pgde')
        self.delay = delay
        self.busy = False
        ActionServer(self, EvaluateMorphology, '~/evaluate', self.execute, goal_callback=self.on_goal,
                     callback_group=ReentrantCallbackGroup())

    def on_goal(self, _goal):
        if self.busy:
            return GoalResponse.REJECT
        self.busy = True
        return GoalResponse.ACCEPT

    def execute(self, goal_handle):
        try:
            body = goal_handle.request.body
            print(f'goal {body.id}', flush=True)
            steps = 4
            for i in range(steps):
                time.sleep(self.delay / steps)
                goal_handle.publish_feedback(EvaluateMorphology.Feedback(progress=(i + 1) / steps, steps_done=i + 1))
            result = EvaluateMorphology.Result()
            ev = result.evaluation
            ev.body, ev.task, ev.seed, ev.generation = body, goal_handle.request.task, goal_handle.request.seed, \
                goal_handle.request.generation
            voxels = bytes(body.voxels)
            ev.fitness = float(sum(v in (3, 4) for v in voxels) + 0.1 * voxels.count(1))
            ev.ok = True
            ev.evaluator = self.get_fully_qualified_name()
            ev.env_steps = steps
            goal_handle.succeed()
            return result
        finally:
            self.busy = False


def main():
    rclpy.init()
    node = ExternalEvaluator(sys.argv[1], float(sys.argv[2]) if len(sys.argv) > 2 else 0.05)
    executor = MultiThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
