"""PGDE evaluator: voxel soft-body simulator (sim, terrain), EvoGym-style tasks (tasks), rendering (render),
PPO fitness and the ROS node.  Only node.py imports rclpy."""
