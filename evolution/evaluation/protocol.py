"""What every evaluator promises, and the batch bookkeeping the parallel ones share.

Every evaluator is a context manager (``with make_evaluator(...) as ev:``; leaving the
block closes it, however it is left).

All evaluators give identical results for a given batch — an evaluation is a pure function
of (genome, previous best, training pushes) in a deterministic simulator — so a seed fixes a run whatever
the backend and the number of workers. Results come back in batch order.
"""

from __future__ import annotations

from collections import deque
from typing import Callable, Protocol

import numpy as np

from evolution.evaluation.fitness import Outcome
from evolution.individual import Evaluation

Progress = Callable[[int, int], None]  # (done, total)
Cancel = Callable[[], bool]  # True = abandon the batch
MAX_ATTEMPTS = 3


class Cancelled(Exception):
    """The batch was abandoned because ``cancel()`` said so (results are discarded)."""


class EvaluatorUnavailable(RuntimeError):
    """The backend cannot start (e.g. the Ray cluster refuses the connection); the message
    is one line for the user."""


class Evaluator(Protocol):
    workers: int

    def evaluate(self, genomes: list[np.ndarray], prev_best: float | None, record: bool = True,
                 progress: Progress | None = None, cancel: Cancel | None = None,
                 pushes: tuple = ()) -> list[Evaluation]:
        """``pushes``: the batch's training pushes, the same for every genome
        (:func:`evolution.evaluation.fitness.training_pushes`)."""

    def close(self) -> None: ...

    def __enter__(self) -> "Evaluator": ...

    def __exit__(self, *exc) -> None: ...


class Closing:
    """The evaluators' ``with`` support: entering gives the evaluator, leaving closes it."""

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class Batch:
    """The bookkeeping of one batch on a parallel backend: which tasks are queued, how
    often each was sent, the results in batch order, progress. A task whose worker died
    goes back to the front of the queue; after MAX_ATTEMPTS it is recorded as failed."""

    def __init__(self, n: int, prev_best: float | None, progress: Progress | None):
        self.n = n
        self.prev_best = prev_best
        self.progress = progress
        self.results: list[Evaluation | None] = [None] * n
        self.attempts = [0] * n
        self.queue: deque[int] = deque(range(n))
        self.done = 0

    @property
    def finished(self) -> bool:
        return self.done >= self.n

    def take(self) -> int:
        t = self.queue.popleft()
        self.attempts[t] += 1
        return t

    def give_back(self, t: int) -> None:
        """Sending failed before the task reached a worker: it does not count as an attempt."""
        self.attempts[t] -= 1
        self.queue.appendleft(t)

    def result(self, t: int, ev: Evaluation) -> None:
        self.results[t] = ev
        self._count()

    def lost(self, t: int) -> None:
        """The worker evaluating task t died."""
        if self.attempts[t] >= MAX_ATTEMPTS:
            self.results[t] = Evaluation(0.0, Outcome.FAILED, 0, 0.0, self.prev_best)
            self._count()
        else:
            self.queue.appendleft(t)

    def _count(self) -> None:
        self.done += 1
        if self.progress:
            self.progress(self.done, self.n)


