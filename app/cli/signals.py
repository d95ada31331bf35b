"""Stopping by signal: Ctrl-C (SIGINT) or SIGTERM ends ``evolab run`` and ``evolab resume``
within a few seconds, like ``serve``; a Ctrl-C while evolab starts waits for a safe point.

The handlers are installed explicitly because a process started in the background by a
shell inherits SIGINT *ignored*, and Python then never raises KeyboardInterrupt (measured:
a backgrounded humanoid ``run`` ran on for its whole length after a SIGINT). The first
signal asks the run to stop — the generation in flight is abandoned at once and
recomputed, identically, on resume; everything completed is already committed — a second
one raises KeyboardInterrupt on the spot.
"""

from __future__ import annotations

import signal
import sys
import threading
from contextlib import contextmanager
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Received(list):
    """The signals a block of :func:`stop_on_signals` received so far; :meth:`release`
    puts the previous handlers back before the block ends (e.g. just before a server that
    handles Ctrl-C itself starts)."""

    _restore: Callable[[], None] | None = None

    def release(self) -> None:
        if self._restore is not None:
            self._restore()
            self._restore = None


@contextmanager
def stop_on_signals(stop: Callable[[], None], signals=STOP_SIGNALS):
    """Inside the block the first of ``signals`` calls ``stop()``, a second raises
    KeyboardInterrupt; the previous handlers come back afterwards. Yields the
    :class:`Received` signals."""
    received = Received()

    def handler(signum, frame):
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt
        stop()

    previous = {s: signal.signal(s, handler) for s in signals}
    received._restore = lambda: [signal.signal(s, h) for s, h in previous.items()]
    try:
        yield received
    finally:
        received.release()


@contextmanager
def deferred_interrupt(note: str | None = None, signals=(signal.SIGINT,)):
    """Inside the block (or until :meth:`Received.release`) a first Ctrl-C (or another of
    ``signals``) is only recorded (``note``, if given, is printed to stderr) and a second
    raises KeyboardInterrupt at once; the previous handlers come back afterwards.

    For start-up: a KeyboardInterrupt raised inside a third-party import or a pool start
    comes out as anything — pydantic-core turns it into a ``SchemaError``, a half-imported
    module into a ``TypeError``, a parent stopped mid-spawn leaves its child an
    ``EOFError`` (all measured with Ctrl-C at random moments of ``serve``'s start) — so the
    caller looks at the record when start-up is done. Only the main thread may install a
    handler; elsewhere the block changes nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield Received()
        return

    def say() -> None:
        if note:
            print(note, file=sys.stderr, flush=True)

    with stop_on_signals(say, signals) as received:
        yield received


@contextmanager
def terminate_as_interrupt():
    """Inside the block SIGTERM raises KeyboardInterrupt, as Ctrl-C does: a server that
    handles both (uvicorn re-raises the one it caught once it has stopped) then ends through
    the caller's clean-up instead of being killed by SIGTERM's default action."""
    def handler(signum, frame):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
