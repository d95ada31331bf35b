"""The CLI's signal handling (unit level; the end-to-end check drives a real ``evolab run``)."""

from __future__ import annotations

import os
import signal

import pytest

from app.cli.signals import stop_on_signals


def test_first_signal_stops_second_interrupts_then_handlers_return():
    before = signal.getsignal(signal.SIGINT)
    stops = []
    with stop_on_signals(lambda: stops.append(True)) as received:
        os.kill(os.getpid(), signal.SIGTERM)
        assert stops == [True] and received == [signal.SIGTERM]
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is before


def test_an_inherited_ignore_is_overridden_inside_and_restored_after():
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        stops = []
        with stop_on_signals(lambda: stops.append(True)):
            os.kill(os.getpid(), signal.SIGINT)
        assert stops == [True]
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, old)
