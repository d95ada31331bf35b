"""Stopping a headless run by signal: Ctrl-C (SIGINT) or SIGTERM ends ``evolab run`` and
``evolab resume`` within a few seconds, like ``serve``.

The handlers are installed explicitly because a process started in the background by a
shell inherits SIGINT *ignored*, and Python then never raises KeyboardInterrupt (measured:
a backgrounded humanoid ``run`` ran on for its whole length after a SIGINT). The first
signal asks the run to stop — the generation in flight is abandoned at once and
recomputed, identically, on resume; everything completed is already committed — a second
one raises KeyboardInterrupt on the spot.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager
from typing import Callable

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def stop_on_signals(stop: Callable[[], None], signals=STOP_SIGNALS):
    """Inside the block the first of ``signals`` calls ``stop()``, a second raises
    KeyboardInterrupt; the previous handlers come back afterwards. Yields a list that
    holds the signals received."""
    received: list[int] = []

    def handler(signum, frame):
        received.append(signum)
        if len(received) > 1:
            raise KeyboardInterrupt
        stop()

    previous = {s: signal.signal(s, handler) for s in signals}
    try:
        yield received
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
