"""The run's MCAP bag: readable by rosbags and mcap, tolerant reading, kill -9, resume, the best
body's picture as a standard sensor_msgs/msg/Image."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from pgde_evolver.bag import BagError, read_records, read_run, summary_table
from pgde_evolver.config import EvolutionConfig
from pgde_evolver.loop import run_evolution
from pgde_evolver.messages import TOPIC_BEST_BODY_IMAGE, TOPICS, schema_text, type_name
from pgde_evolver.recording import BagRecorder, resumed_bag_path

CFG = dict(budget=60, seed=9, run_id='rec')


def record(fakes, path, evaluator=None, **params):
    cfg = EvolutionConfig(**dict(CFG, **params))
    evaluator = evaluator or fakes.Evaluator()
    with BagRecorder(path) as rec:
        result = run_evolution(cfg, evaluator.evaluate, fakes.FakeGenerator(), observers=[rec], progress=None)
    return cfg, result


def key(summaries):
    """What must be equal between two runs (wall times and notes aside; repr: NaN equals NaN)."""
    return [(s.index, [c.id for c in s.population], list(s.population_fitness), s.p_m, s.n_m, s.n_d,
             s.evaluations_used, [(r.candidate.id, r.candidate.seed, r.ok, repr(r.fitness)) for r in s.offspring])
            for s in summaries]


@pytest.fixture(scope='module')
def recorded(tmp_path_factory, fakes):
    path = tmp_path_factory.mktemp('bag') / 'run.mcap'
    cfg, result = record(fakes, path, evaluator=fakes.Evaluator(bad={4: 'nan'}))
    return path, cfg, result


def test_bag_reads_back_every_generation(recorded):
    path, cfg, result = recorded
    contents = read_run(path)
    assert contents.error == '' and contents.run_id == 'rec'
    assert contents.config() == EvolutionConfig(**CFG)
    assert key(contents.summaries) == key(result.summaries)
    assert len(contents.evaluations) == cfg.budget and sorted(contents.candidates) == list(range(6))
    assert sorted(contents.reports) == list(range(1, 6))
    assert not contents.summaries[0].offspring[4].ok
    table = summary_table(contents)
    assert len(table.splitlines()) == 2 + len(result.summaries) and 'WARNING' not in table


def test_bag_says_on_what_kind_of_cpu_it_was_recorded(recorded):
    # the last bits of a fitness depend on it (docs/evaluator.md, "Determinism")
    from pgde_evolver.loop import cpu_kind
    versions = read_run(recorded[0]).versions
    assert versions['cpu'] == cpu_kind() and versions['cpu'].endswith('AVX-512')
    assert len(versions['cpu']) > len('no AVX-512')


def test_bag_is_readable_by_rosbags(recorded):
    from rosbags.highlevel import AnyReader
    path, cfg, result = recorded
    counts, gens = {}, []
    with AnyReader([Path(path)]) as reader:  # types come from the bag's own ros2msg schemas
        for conn, _, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == '/pgde/generation':
                msg = reader.deserialize(raw, conn.msgtype)
                gens.append((msg.index, msg.best_fitness, len(msg.offspring), msg.offspring[0].body.id))
        assert {c.msgtype for c in reader.connections} == {type_name(t) for t in TOPICS.values()}
        assert 'sensor_msgs/msg/Image' in {c.msgtype for c in reader.connections}
    assert counts == {'/pgde/run_info': 1, '/pgde/candidates': 6, '/pgde/evaluations': 60,
                      '/pgde/generator_report': 5, '/pgde/best_body_image': 6, '/pgde/generation': 6}
    assert gens == [(s.index, s.best_fitness, len(s.offspring), s.offspring[0].candidate.id)
                    for s in result.summaries]


def test_bag_is_a_ros2_profile_mcap(recorded):
    from mcap.reader import make_reader
    path, _, result = recorded
    with open(path, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == 1 + 6 + 60 + 5 + 6 + 6
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        gen_schema = next(s for s in summary.schemas.values() if s.name == 'pgde_interfaces/msg/Generation')
        assert gen_schema.data.decode() == schema_text('pgde_interfaces/msg/Generation')
        assert '=' * 80 + '\nMSG: pgde_interfaces/msg/Morphology\n' in gen_schema.data.decode()
        n_gen = sum(1 for _, ch, _ in reader.iter_messages(topics=['/pgde/generation']))
    assert n_gen == len(result.summaries)


def test_best_body_images_decode_with_the_standard_sensor_msgs_schema(recorded):
    """Read with mcap, decoded with rosbags' own sensor_msgs/msg/Image (not the bag's schema): the
    picture a viewer such as Foxglove shows is the project's drawing of each generation's best body."""
    from mcap.reader import make_reader
    from rosbags.typesys import Stores, get_typestore
    from pgde_evaluator.render import COLORS
    from pgde_core import EMPTY
    from pgde_evolver.pictures import body_image
    path, _, result = recorded
    standard = get_typestore(Stores.ROS2_JAZZY)
    images, order = [], []
    with open(path, 'rb') as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=[TOPIC_BEST_BODY_IMAGE, '/pgde/generation'],
                                                                     log_time_order=True):
            order.append(channel.topic)
            if channel.topic == TOPIC_BEST_BODY_IMAGE:
                assert (schema.name, schema.encoding, channel.message_encoding) == ('sensor_msgs/msg/Image',
                                                                                    'ros2msg', 'cdr')
                images.append(standard.deserialize_cdr(message.data, 'sensor_msgs/msg/Image'))
    assert order == [TOPIC_BEST_BODY_IMAGE, '/pgde/generation'] * len(result.summaries), 'picture, then its generation'
    for image, summary in zip(images, result.summaries):
        assert image.encoding == 'rgb8' and image.is_bigendian == 0 and image.step == 3 * image.width
        assert image.width * image.height * 3 == len(image.data) and image.width == image.height == 160
        pixels = np.asarray(image.data, dtype=np.uint8).reshape(image.height, image.width, 3)
        present = {tuple(int(v) for v in p) for p in pixels.reshape(-1, 3)}
        body = summary.best.body
        assert {COLORS[int(t)] for t in np.unique(body) if t != EMPTY} <= present, 'the body is drawn'
        assert np.array_equal(pixels, body_image(body, 32))
        assert image.header.stamp.sec > 0


def test_truncated_or_corrupt_bag_yields_complete_generations(recorded, tmp_path):
    path, _, result = recorded
    data = path.read_bytes()
    full = key(result.summaries)
    seen_counts = set()
    for cut in range(0, len(data), max(1, len(data) // 150)):
        part = tmp_path / 'cut.mcap'
        part.write_bytes(data[:cut])
        try:
            contents = read_run(part)
        except BagError as exc:
            assert 'no RunInfo' in str(exc) or 'no run' in str(exc)
            continue
        n = len(contents.summaries)
        assert key(contents.summaries) == full[:n]
        assert 'truncated or corrupt' in contents.error
        assert f'{n} complete generation(s) shown' in summary_table(contents)
        seen_counts.add(n)
    assert seen_counts >= set(range(len(full)))  # every prefix of generations was seen
    damaged = bytearray(data)
    mid = len(data) // 2
    damaged[mid:mid + 64] = bytes(b ^ 0xFF for b in damaged[mid:mid + 64])  # spans a record's data for sure
    (tmp_path / 'bad.mcap').write_bytes(damaged)
    contents = read_run(tmp_path / 'bad.mcap')
    assert contents.error and 0 < len(contents.summaries) < len(full)
    assert key(contents.summaries) == full[:len(contents.summaries)]
    (tmp_path / 'junk.mcap').write_bytes(b'not an mcap file at all')
    with pytest.raises(BagError, match='no run'):
        read_run(tmp_path / 'junk.mcap')
    with pytest.raises(BagError, match='no such bag'):
        read_run(tmp_path / 'missing.mcap')


@pytest.mark.parametrize('crash_after, plain', [(10, False), (47, False), (47, True), (55, False)])
def test_resume_equals_uninterrupted(fakes, tmp_path, crash_after, plain):
    _, full = record(fakes, tmp_path / 'full.mcap')
    bag = tmp_path / 'run.mcap'
    cfg = EvolutionConfig(**CFG)
    first = fakes.Evaluator(crash_after=crash_after)
    rec = BagRecorder(bag)  # never closed: the process "died"
    with pytest.raises(fakes.Crash):
        run_evolution(cfg, first.evaluate_plain if plain else first.evaluate, fakes.FakeGenerator(),
                      observers=[rec], progress=None)
    state = read_run(bag).resume_state()
    assert state.generation == (crash_after - 10) // 10  # generation 0 has 10 evaluations, later ones 10
    reused = len(state.pending_results)
    assert reused == (0 if plain else crash_after - state.evaluations_used)
    second = fakes.Evaluator()
    new_bag = resumed_bag_path(bag)
    assert new_bag.name == 'run.resume1.mcap'
    with BagRecorder(new_bag, copy_from=bag) as rec2:
        resumed = run_evolution(cfg, second.evaluate, fakes.FakeGenerator(), observers=[rec2], resume=state,
                                progress=None)
    assert key(resumed.summaries) == key(full.summaries)
    first_ids = {c.id for c in first.calls}
    if not plain:
        assert not first_ids & {c.id for c in second.calls}, 'an evaluation was redone'
        assert len(first.calls) + len(second.calls) == cfg.budget
    contents = read_run(new_bag)
    assert contents.error == '' and key(contents.summaries) == key(full.summaries)
    assert len(contents.resumes) == 1 and contents.resumes[0]['resumed_after_generation'] == str(state.generation)
    pictures = [t for t, _, _ in read_records(new_bag)[0] if t == TOPIC_BEST_BODY_IMAGE]
    assert len(pictures) == len(full.summaries), 'the copied generations keep their pictures'
    if not plain:
        assert len(contents.evaluations) == cfg.budget
    assert resumed_bag_path(new_bag).name == 'run.resume2.mcap'


CHILD = textwrap.dedent('''
    import os, signal, sys
    sys.path.insert(0, {test_dir!r})
    from conftest import Evaluator, FakeGenerator
    from pgde_evolver.config import EvolutionConfig
    from pgde_evolver.loop import run_evolution
    from pgde_evolver.recording import BagRecorder

    class Killed(Evaluator):
        def _one(self, cand):
            if len(self.calls) == {kill_at}:
                os.kill(os.getpid(), signal.SIGKILL)  # no cleanup, no close: like a crash
            return super()._one(cand)

    cfg = EvolutionConfig(**{cfg!r})
    run_evolution(cfg, Killed().evaluate, FakeGenerator(), observers=[BagRecorder({bag!r})], progress=None)
''')


def test_kill_9_mid_run_leaves_the_bag_readable_and_resumable(fakes, tmp_path):
    bag = tmp_path / 'killed.mcap'
    code = CHILD.format(test_dir=str(Path(__file__).parent), kill_at=33, cfg=CFG, bag=str(bag))
    proc = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120,
                          env=dict(os.environ))
    assert proc.returncode == -9, proc.stderr
    contents = read_run(bag)
    assert 'truncated or corrupt' in contents.error
    assert len(contents.summaries) == 3 and len(contents.evaluations) == 33  # nothing written was lost
    state = contents.resume_state()
    assert state.generation == 2 and len(state.pending_results) == 3
    second = fakes.Evaluator()
    with BagRecorder(resumed_bag_path(bag), copy_from=bag) as rec:
        resumed = run_evolution(EvolutionConfig(**CFG), second.evaluate, fakes.FakeGenerator(), observers=[rec],
                                resume=state, progress=None)
    _, full = record(fakes, tmp_path / 'full.mcap')
    assert key(resumed.summaries) == key(full.summaries) and len(second.calls) == CFG['budget'] - 33

