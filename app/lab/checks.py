"""Validation is what runs: a run's settings checked, its body *probed* before anything is
stored or stops.

The probe (:func:`app.runs.probe.probe`) builds the world, the controller and the null-AI
episode and simulates it in a separate process with a time limit; a failure there, like any
failed child-process simulation, reaches the caller as one :class:`InvalidRequest` line.
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

from evolution.evaluation.fitness import Outcome
from sim.body import Body

from ..runs.config import RunConfig
from ..runs.probe import ProbeFailed, ProbeResult, probe
from .errors import InvalidRequest


@contextmanager
def probe_refusals(prefix: str = "") -> Iterator[None]:
    """A child-process simulation that fails (:class:`ProbeFailed`) as an InvalidRequest
    of one line, ``prefix`` before the reason."""
    try:
        yield
    except ProbeFailed as e:
        raise InvalidRequest(f"{prefix}{e}") from None


def run_config(body: Body, preset: str, variant: str, seed: int, terrain: str | None = None) -> RunConfig:
    """A new run's configuration (``terrain`` None: the preset's); an unknown preset or
    variant, a negative seed, a bad terrain: InvalidRequest."""
    try:
        return RunConfig.from_preset(body.name, body.source, preset, variant, seed, terrain=terrain)
    except ValueError as e:
        raise InvalidRequest(str(e)) from None


def probe_run(config: RunConfig, timeout: float) -> ProbeResult:
    """Simulate the run's null-AI in a separate process (time limit): InvalidRequest if it fails
    or blows up (the physics diverges with the motors off)."""
    with probe_refusals(f"body {config.body_name}: "):
        checked = probe(config.eval_context(), timeout)
    if checked.null_evaluation.outcome == Outcome.FAILED:
        raise InvalidRequest(f"body {config.body_name}: its null-AI episode blows up (the simulation diverges"
                             " with every motor off); check its dimensions, joints and limits")
    return checked
