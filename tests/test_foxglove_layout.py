"""docs/foxglove-layout.json is a Foxglove layout whose panels point at what the evolver records."""

import json
from pathlib import Path

from pgde_evolver.messages import TOPIC_BEST_BODY_IMAGE, TOPIC_GENERATION, TOPICS, type_name

LAYOUT = Path(__file__).resolve().parents[1] / 'docs' / 'foxglove-layout.json'


def leaves(tree):
    """Panel ids of a Foxglove mosaic layout tree (a panel id, or a split of two subtrees)."""
    if isinstance(tree, str):
        return [tree]
    assert tree['direction'] in ('row', 'column') and 0 < tree['splitPercentage'] < 100
    return leaves(tree['first']) + leaves(tree['second'])


def topic_and_field(path):
    """'/pgde/generation.best_fitness' -> ('/pgde/generation', 'best_fitness')."""
    topic, _, field = path.partition('.')
    return topic, field


def test_layout_panels_show_the_recorded_picture_fitness_ratio_and_generation():
    layout = json.loads(LAYOUT.read_text())
    assert set(layout) == {'configById', 'globalVariables', 'userNodes', 'playbackConfig', 'layout'}
    panels = leaves(layout['layout'])
    assert sorted(panels) == sorted(layout['configById']), 'every panel in the tree has its config, and only those'
    by_type = {panel.split('!')[0]: layout['configById'][panel] for panel in panels}
    assert set(by_type) == {'Image', 'Plot', 'RawMessages'}

    image_topic = by_type['Image']['imageMode']['imageTopic']
    assert image_topic == TOPIC_BEST_BODY_IMAGE and type_name(TOPICS[image_topic]) == 'sensor_msgs/msg/Image'

    generation_fields = TOPICS[TOPIC_GENERATION].get_fields_and_field_types()
    plot = by_type['Plot']
    series = [topic_and_field(p['value']) for p in plot['paths'] if p['enabled']]
    assert series == [(TOPIC_GENERATION, 'best_fitness'), (TOPIC_GENERATION, 'mean_fitness'), (TOPIC_GENERATION, 'p_m')]
    assert plot['xAxisVal'] == 'custom' and topic_and_field(plot['xAxisPath']['value']) == (TOPIC_GENERATION, 'index')
    for _, field in series + [(None, 'index')]:
        assert generation_fields[field] in ('double', 'int32'), f'{field} is a plottable number'

    assert by_type['RawMessages']['topicPath'] == TOPIC_GENERATION
