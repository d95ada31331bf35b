"""The serial evaluator: one world in this process, genome after genome."""

from __future__ import annotations

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.protocol import Cancelled, Closing


class SerialEvaluator(Closing):
    """``episode``: a world already built for ``ctx`` to simulate in (default: a new one)."""

    def __init__(self, ctx: EvalContext, episode: EpisodeEvaluator | None = None):
        self.ctx = ctx
        self.workers = 1
        self._ev = episode if episode is not None else EpisodeEvaluator(ctx)

    def evaluate(self, genomes, prev_best, record=True, progress=None, cancel=None, pushes=()):
        out = []
        for i, g in enumerate(genomes):
            if cancel is not None and cancel():
                raise Cancelled()
            out.append(self._ev.evaluate(g, prev_best, record, pushes=pushes))
            if progress:
                progress(i + 1, len(genomes))
        return out
