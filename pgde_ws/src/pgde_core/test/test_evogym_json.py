import json

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from pgde_core import (SPEED_BOT, InvalidBodyError, body_from_json_dict, body_to_json_dict, load_body_json,
                       sample_random_body, save_body_json)


def test_evogym_indexing_is_bottom_up():
    # a 2x3 body: top row [3,0,0], bottom row [1,1,2]
    data = body_to_json_dict([[3, 0, 0], [1, 1, 2]])
    obj = data['objects']['robot']
    assert data['grid_width'] == 3 and data['grid_height'] == 2
    assert obj['indices'] == [0, 1, 2, 3]           # bottom row is y=0: indices 0..2, top-left is 3
    assert obj['types'] == [1, 1, 2, 3]
    assert obj['neighbors']['3'] == [0]
    assert obj['neighbors']['1'] == [0, 2]


@given(st.integers(0, 2**32 - 1))
@settings(max_examples=40)
def test_round_trip(seed):
    body = sample_random_body(np.random.default_rng(seed))
    back = body_from_json_dict(body_to_json_dict(body))
    nz = np.argwhere(body)
    (r0, c0), (r1, c1) = nz.min(0), nz.max(0) + 1
    assert np.array_equal(back, body[r0:r1, c0:c1])  # EvoGym's loader crops to the bounding box


def test_file_round_trip_and_errors(tmp_path):
    path = tmp_path / 'speed_bot.json'
    save_body_json(SPEED_BOT, path)
    assert np.array_equal(load_body_json(path), np.array(SPEED_BOT)[1:])
    (tmp_path / 'bad.json').write_text('{nope')
    with pytest.raises(ValueError, match='not valid JSON'):
        load_body_json(tmp_path / 'bad.json')
    with pytest.raises(ValueError, match='outside'):
        body_from_json_dict({'grid_width': 2, 'grid_height': 2, 'objects': {'r': {'indices': [9], 'types': [3]}}})
    with pytest.raises(InvalidBodyError, match='no_actuator'):
        body_from_json_dict({'structure': [[1, 1]]})
    (tmp_path / 'plain.json').write_text(json.dumps({'structure': SPEED_BOT}))
    assert np.array_equal(load_body_json(tmp_path / 'plain.json'), SPEED_BOT)
