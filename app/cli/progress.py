"""The progress of a headless run on stderr: a tqdm bar per generation (evaluations done
within it, rate, ETA; only on a terminal) and one summary line per completed generation. Generations are
counted from 0 as everywhere else (the lab, the API, ``serve``'s lines): "generation 0 ·
1 of 5 complete"."""

from __future__ import annotations

import sys

from tqdm import tqdm

from ..runs.runner import RunListener


def _walk(stats) -> str:
    """The elite's upright seconds and forward metres, where the run measured them."""
    if stats.elite_upright_s is None or stats.elite_forward_m is None:
        return ""
    return f"  elite {stats.elite_upright_s:.1f} s {stats.elite_forward_m:.2f} m"


class ProgressBar(RunListener):
    def __init__(self, target: int, stream=sys.stderr):
        self.target = target
        self.stream = stream
        self._bar: tqdm | None = None
        self._generation: int | None = None

    def on_progress(self, generation, done, total, elapsed):
        if self._bar is None or generation != self._generation:
            self._close()
            self._generation = generation
            self._bar = tqdm(total=total, desc=f"generation {generation} · {generation} of {self.target} complete",
                             unit="eval", file=self.stream, leave=False, dynamic_ncols=True,
                             disable=None)  # None: no bar unless the stream is a terminal
        if self._bar.total != total:  # the expected count shrinks as unchanged members are skipped
            self._bar.total = total
        self._bar.update(done - self._bar.n)

    def on_generation(self, generation, stats, heads):
        self._close()
        tqdm.write(f"generation {generation} · {generation + 1} of {self.target} complete: best {stats.best:.4f}  mean {stats.mean:.4f}"
                   f"  dropped {stats.dropped:.0%}  rejected {stats.rejected:.0%}"
                   f"  mimic {stats.learned_by_mimicking:.0%}{_walk(stats)}  {stats.evaluations} evals"
                   f"  {stats.seconds:.1f} s",
                   file=self.stream)

    def _close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def close(self) -> None:
        self._close()
