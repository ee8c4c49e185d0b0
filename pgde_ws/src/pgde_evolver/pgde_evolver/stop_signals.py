"""Ctrl-C (SIGINT) and `kill PID` (SIGTERM) as one clean stop, for the evolver node and the bench.

A script that starts a process in its background makes it ignore SIGINT, so SIGTERM must stop it the
same way.  Kept apart from the node so that the bench, which does not import rclpy, uses the same code."""
from __future__ import annotations

import contextlib
import signal
from typing import Iterator, Optional, Sequence


class StopSignals:
    """While ``installed()``, SIGINT and SIGTERM raise KeyboardInterrupt in the main thread, except inside
    ``held()``: there the signal waits until the block ends, so a bag write is never torn.  Once a stop has
    begun, further signals are only noted: the clean-up is bounded and finishes.  A signal ignored on entry
    stays ignored; the handlers before are restored when ``installed()`` ends, so an in-process caller keeps
    its own."""

    def __init__(self, signals: Sequence[int] = (signal.SIGINT, signal.SIGTERM)):
        self.signals = tuple(signals)
        self.signum: Optional[int] = None
        self._depth = 0
        self._pending = False
        self._stopping = False

    @contextlib.contextmanager
    def installed(self) -> Iterator['StopSignals']:
        # A signal ignored on entry stays ignored: a script's background job ignores SIGINT, as its shell means.
        before = {sig: signal.signal(sig, self._handle) for sig in self.signals
                  if signal.getsignal(sig) is not signal.SIG_IGN}
        try:
            yield self
        finally:
            for sig, handler in before.items():
                signal.signal(sig, handler)

    def _handle(self, signum, _frame):
        if self._stopping:
            return
        self.signum = signum
        if self._depth:
            self._pending = True
        else:
            self._stop()

    def _stop(self):
        self._stopping = True
        raise KeyboardInterrupt

    def stopping(self):
        """A stop has begun by other means (the run failed): signals from now on are only noted."""
        self._stopping = True

    @contextlib.contextmanager
    def held(self):
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if not self._depth and self._pending and not self._stopping:
                self._pending = False
                self._stop()
