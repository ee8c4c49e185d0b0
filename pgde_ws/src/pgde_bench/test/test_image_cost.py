"""image_cost: what drawing, recording and publishing the best body's picture adds to a generation."""

import json

import pytest

from pgde_bench import image_cost


def test_image_cost_measures_the_cost_of_the_picture(capsys):
    assert image_cost.main(['--generations', '3', '--json']) == 0
    figures = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert figures['generations'] == 4 and figures['image_raw_bytes'] == 160 * 160 * 3
    assert 0 < figures['image_bytes'] < figures['image_raw_bytes'], 'the flat colours compress'
    assert all(figures[k] > 0 for k in ('draw_ms', 'image_msg_ms', 'record_image_ms', 'publish_image_ms'))
    assert figures['added_per_generation_ms'] == pytest.approx(
        2 * figures['image_msg_ms'] + figures['record_image_ms'] + figures['publish_image_ms'], abs=1e-3)
    with pytest.raises(SystemExit):
        image_cost.main(['--generations', '0'])
