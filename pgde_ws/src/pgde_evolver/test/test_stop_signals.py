"""StopSignals, the evolver node's and the bench's stop on Ctrl-C or `kill PID`, without a ROS graph."""
import os
import signal

import pytest

from pgde_evolver.stop_signals import StopSignals


def send(signum):
    os.kill(os.getpid(), signum)  # delivered to the main thread before os.kill returns to Python code


@pytest.fixture(autouse=True)
def handlers_as_in_a_terminal():
    """Each test starts from Python's own handlers, also where the suite runs as a script's background job
    (SIGINT ignored on entry, which StopSignals rightly keeps ignored), and leaves the runner's as they were."""
    before = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
              signal.SIGTERM: signal.signal(signal.SIGTERM, signal.SIG_DFL)}
    yield
    for sig, handler in before.items():
        signal.signal(sig, handler)


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
def test_a_signal_raises_keyboard_interrupt_and_later_ones_are_only_noted(signum):
    stop = StopSignals()
    with stop.installed():
        with pytest.raises(KeyboardInterrupt):
            send(signum)
        send(signal.SIGINT)  # the clean-up after a stop is not cut short
        send(signal.SIGTERM)
    assert stop.signum == signum


def test_a_signal_inside_held_waits_for_the_block_to_end():
    stop = StopSignals()
    written = []
    with stop.installed():
        with pytest.raises(KeyboardInterrupt):
            with stop.held():
                send(signal.SIGTERM)
                written.append('the whole record')
            written.append('not reached')
    assert written == ['the whole record']
    assert stop.signum == signal.SIGTERM


def test_after_stopping_no_signal_raises():
    stop = StopSignals()
    with stop.installed():
        stop.stopping()
        send(signal.SIGTERM)
        with stop.held():
            send(signal.SIGINT)
    assert stop.signum is None


def test_the_callers_handlers_are_restored_and_an_ignored_signal_stays_ignored():
    caught = []
    before_term = signal.signal(signal.SIGTERM, lambda signum, frame: caught.append(signum))
    before_int = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with StopSignals().installed():
            send(signal.SIGINT)  # ignored, as a script's background job ignores it
            assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        send(signal.SIGTERM)
        assert caught == [signal.SIGTERM]
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, before_term)
        signal.signal(signal.SIGINT, before_int)
