"""PGDE evolver: the evolution loop (no ROS), its MCAP recording, resume, replay and report."""

__version__ = '0.1.0'
