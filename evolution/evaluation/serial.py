"""The serial evaluator: one world in this process, genome after genome."""

from __future__ import annotations

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.protocol import Cancelled


class SerialEvaluator:
    def __init__(self, ctx: EvalContext):
        self.ctx = ctx
        self.workers = 1
        self._ev = EpisodeEvaluator(ctx)

    def evaluate(self, genomes, prev_best, record=True, progress=None, cancel=None):
        out = []
        for i, g in enumerate(genomes):
            if cancel is not None and cancel():
                raise Cancelled()
            out.append(self._ev.evaluate(g, prev_best, record))
            if progress:
                progress(i + 1, len(genomes))
        return out

    def close(self) -> None:
        pass
