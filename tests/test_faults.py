"""Fault suite: an evaluator paused past its timeout, a generator killed mid-request.

(The killed evaluator and the killed-and-resumed evolver are in test_evolver_ros.py.)  Each run
must complete with every evaluation done exactly once and a consistent bag.
"""

import signal

import pytest

from pgde_core.processes import wait_for

from ros_testing import TESTS_DIR, read_bag_topics, record_reliability
from test_evolver_ros import bag_of, check_complete, external, finish, start_evolver


@pytest.mark.slow
def test_paused_evaluator_is_routed_around(processes, tmp_path):
    paused = external(processes, 'paused', delay=1.0)
    external(processes, 'healthy', delay=1.0)
    evolver = start_evolver(processes, tmp_path, method='ga', budget=10, run_id='pause', feedback_timeout_s=3.0)
    assert wait_for(lambda: 'goal ' in paused.output(), 60), evolver.output()
    stuck_body = paused.output().split('goal ')[1].split()[0]
    paused.signal(signal.SIGSTOP)          # stays stopped past feedback_timeout_s, until the test ends
    finish(evolver)
    evaluations, gens = check_complete(read_bag_topics(bag_of(tmp_path, 'pause')), 10)
    assert {e.body.id: e for e in evaluations}[stuck_body].evaluator == '/pgde/healthy'
    record_reliability('fault', 'an evaluator paused (SIGSTOP) mid-goal, past the feedback timeout',
                       f'goal re-sent to another evaluator; run complete, {len(evaluations)} evaluations, each once')


@pytest.mark.slow
def test_generator_killed_mid_request_falls_back_to_mutation(processes, tmp_path):
    stalling = processes.python(str(TESTS_DIR / 'stalling_generator.py'), name='stalling')
    external(processes, 'worker', delay=0.05)
    evolver = start_evolver(processes, tmp_path, method='pgde', budget=12, run_id='gen-kill',
                            generator_timeout_s=5.0, generator_retries=1)
    assert wait_for(lambda: 'request' in stalling.output(), 120), evolver.output()
    stalling.signal(signal.SIGKILL)        # dies holding the request
    finish(evolver)
    evaluations, gens = check_complete(read_bag_topics(bag_of(tmp_path, 'gen-kill')), 12)
    fallback = [g for g in gens if g.generator_fallback]
    assert fallback and all(g.note for g in fallback), 'the fallback is recorded with a reason'
    assert all(e.body.origin in ('init', 'mutation') for e in evaluations)
    reports = read_bag_topics(bag_of(tmp_path, 'gen-kill')).get('/pgde/generator_report', [])
    assert any(r.failed for r in reports), 'the failed call is in the generator diagnostics'
    record_reliability('fault', 'the generator killed (SIGKILL) while holding a request',
                       f'evolver timed out, retried, made {len(fallback)} generation(s) by mutation and recorded '
                       'generator_fallback; run complete, each evaluation once')
