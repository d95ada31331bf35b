"""A run is tried completely, in another process with a time limit, before it replaces anything."""

from __future__ import annotations

import signal
from dataclasses import replace
from pathlib import Path

import pytest

from app.runs import probe as probe_module
from app.runs.probe import ProbeFailed, ProbeTimeout, probe
from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from sim.settings import PhysicsSettings
from support import degenerate_body

SMALL = (Path(__file__).resolve().parent.parent / "bodies" / "small.body").read_text()


def test_probe_equals_the_in_process_null_ai():
    ctx = EvalContext(SMALL, "small", physics=PhysicsSettings(episode_steps=200))
    r = probe(ctx, timeout=60)
    local = EpisodeEvaluator(ctx)
    null = local.null_fitness()
    assert r.genome_length == local.genome_length
    assert r.null_evaluation.fitness == null.fitness and r.null_evaluation.outcome == null.outcome
    assert r.null_evaluation.frames is not None and r.null_evaluation.frames.shape == null.frames.shape


def test_a_body_too_slow_to_simulate_is_stopped_at_the_limit(monkeypatch):
    started = []
    real = probe_module.start_with_sigint_blocked
    monkeypatch.setattr(probe_module, "start_with_sigint_blocked", lambda p: (started.append(p), real(p))[1])
    ctx = EvalContext(degenerate_body(), "degenerate")
    with pytest.raises(ProbeTimeout, match="did not finish within 3 s"):
        probe(ctx, timeout=3)
    (child,) = started
    assert child.exitcode == -signal.SIGKILL  # killed at the limit, not waited for


def test_a_controller_that_cannot_be_built_is_one_line():
    ctx = replace(EvalContext(SMALL, "small"), variant="no-such-variant")
    with pytest.raises(ProbeFailed, match="the simulation cannot run this body: ValueError: unknown variant"):
        probe(ctx, timeout=60)


def test_a_genomes_replay_in_a_child_equals_the_in_process_episode():
    """The showcase's replays (the bundled walker) run in a child; what they draw is the
    same DART episode as in this process, frame for frame."""
    import numpy as np

    from app.runs.config import RunConfig
    from app.runs.probe import genome_replay
    from evolution.controllers.factory import make_controller
    from sim.episode import Episode
    from sim.parser import parse_body
    from sim.rollout import run

    cfg = RunConfig.from_preset("small", SMALL, "smoke", "cpg", 0)
    body = parse_body(SMALL, "small")
    ctl = make_controller(body, "cpg", cfg.physics, cfg.controller)
    genome = np.random.default_rng(3).normal(0.0, 0.1, ctl.genome_length)
    frames, fall, summary = genome_replay(cfg, genome, 0.04, seconds=1.0, timeout=60)
    ep = Episode(body, replace(cfg.physics, episode_steps=100))
    ctl.set_genome(genome)
    r = run(ep, ctl, record_every=4)
    assert np.array_equal(frames, ep.poses_from_positions(r.positions))
    assert frames.shape[0] == 26 and fall.shape == frames.shape  # 1 s at 0.04 s, both episodes whole
    assert summary["seconds"] == 1.0 and summary["upright_s"] == r.measurements.upright_s
