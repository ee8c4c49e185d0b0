"""numpy bodies <-> pgde_interfaces messages, and where an evaluator's capacity is published.

The only module of pgde_core that imports ROS types.
"""

from __future__ import annotations

import numpy as np
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

from pgde_interfaces.msg import Morphology

from .morphology import InvalidBodyError, as_body, body_hash, check_valid


def body_to_msg(body, origin: str = '', parent_ids=(), body_id: str | None = None) -> Morphology:
    body = as_body(body)
    msg = Morphology()
    msg.id = body_id if body_id is not None else body_hash(body)
    msg.height, msg.width = int(body.shape[0]), int(body.shape[1])
    msg.voxels = body.reshape(-1).tobytes()
    msg.origin = origin
    msg.parent_ids = list(parent_ids)
    return msg


def body_from_msg(msg: Morphology, validate: bool = True) -> np.ndarray:
    """The body of a message; raises InvalidBodyError naming the reason when it is malformed."""
    h, w = int(msg.height), int(msg.width)
    voxels = np.frombuffer(bytes(msg.voxels), dtype=np.uint8)
    if h == 0 or w == 0:
        raise InvalidBodyError('bad_size', f'message gives a {h}x{w} grid')
    if voxels.size != h * w:
        raise InvalidBodyError('bad_size', f'{voxels.size} voxels for a {h}x{w} grid (need {h * w})')
    grid = voxels.reshape(h, w)
    return check_valid(grid) if validate else as_body(grid)


# An evaluator advertises how many goals it serves at once (pgde_interfaces/msg/EvaluatorCapacity)
# on this topic beside its action, latched so that an evolver starting later still learns it.
CAPACITY_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def capacity_topic(action_name: str) -> str:
    """The capacity topic of an evaluator's action: /pgde/evaluator/evaluate -> /pgde/evaluator/evaluate/capacity."""
    return action_name.rstrip('/') + '/capacity'
