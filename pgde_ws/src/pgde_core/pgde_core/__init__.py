"""Morphology code shared by every PGDE package (pure numpy; ROS only in ros_conversion)."""

from .morphology import (ACTUATORS, DEFAULT_SHAPE, EMPTY, EVOGYM_TYPE_WEIGHTS, H_ACT, NUM_TYPES, RIGID, SOFT,
                         V_ACT, VOXEL_NAMES, VOXEL_TYPES, InvalidBodyError, as_body, body_hash, check_valid,
                         components, is_valid, mutate, render_ascii, repair, sample_random_body)
from .evogym_json import body_from_json_dict, body_to_json_dict, load_body_json, save_body_json

SPEED_BOT = ((0, 0, 0, 0, 0), (2, 3, 3, 3, 1), (1, 3, 3, 3, 1), (3, 1, 0, 1, 3), (3, 0, 0, 0, 3))

__all__ = [
    'ACTUATORS', 'DEFAULT_SHAPE', 'EMPTY', 'EVOGYM_TYPE_WEIGHTS', 'H_ACT', 'NUM_TYPES', 'RIGID', 'SOFT', 'V_ACT',
    'VOXEL_NAMES', 'VOXEL_TYPES', 'InvalidBodyError', 'as_body', 'body_hash', 'check_valid', 'components',
    'is_valid', 'mutate', 'render_ascii', 'repair', 'sample_random_body', 'body_from_json_dict',
    'body_to_json_dict', 'load_body_json', 'save_body_json', 'SPEED_BOT',
]
