import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pgde_core import InvalidBodyError, body_hash, sample_random_body
from pgde_core.ros_conversion import body_from_msg, body_to_msg
from pgde_interfaces.msg import Morphology
from rclpy.serialization import deserialize_message, serialize_message


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=30)
def test_round_trip_through_cdr(seed):
    body = sample_random_body(np.random.default_rng(seed))
    msg = body_to_msg(body, origin='mutation', parent_ids=['p1'])
    back = deserialize_message(serialize_message(msg), Morphology)
    assert back.id == body_hash(body) and list(back.parent_ids) == ['p1'] and back.origin == 'mutation'
    assert np.array_equal(body_from_msg(back), body)


@pytest.mark.parametrize('height, width, voxels, code', [
    (5, 5, bytes(24), 'bad_size'),
    (0, 5, b'', 'bad_size'),
    (1, 2, bytes([3, 9]), 'unknown_type'),
    (1, 3, bytes([3, 0, 3]), 'disconnected'),
    (1, 2, bytes([1, 2]), 'no_actuator'),
])
def test_malformed_messages_are_refused_with_a_reason(height, width, voxels, code):
    msg = Morphology(height=height, width=width, voxels=voxels)
    with pytest.raises(InvalidBodyError) as info:
        body_from_msg(msg)
    assert info.value.reason == code
