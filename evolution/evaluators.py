"""Evaluators: simulate a batch of genomes, serially, in a process pool, or on Ray.

All three give identical results for a given batch — an evaluation is a pure function of
(genome, previous best) in a deterministic simulator — so a seed fixes a run whatever the
backend and the number of workers. Results come back in batch order.

* :class:`SerialEvaluator`: one world in this process.
* :class:`ProcessEvaluator` (the default): one ``spawn``-ed worker process per core, each
  building its world once; one task in flight per worker. A worker that dies is replaced
  and its task sent again (a task that kills three workers is recorded as ``failed``).
* :class:`evolution.ray_evaluator.RayEvaluator`: the same over a Ray cluster (``ray`` extra).
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections import deque
from multiprocessing.connection import wait
from typing import Callable, Protocol

import numpy as np

from .evaluate import EpisodeEvaluator, EvalContext
from .fitness import Outcome
from .individual import Evaluation

Progress = Callable[[int, int], None]  # (done, total)
Cancel = Callable[[], bool]  # True = abandon the batch
MAX_ATTEMPTS = 3


class Cancelled(Exception):
    """The batch was abandoned because ``cancel()`` said so (results are discarded)."""


class Evaluator(Protocol):
    workers: int

    def evaluate(self, genomes: list[np.ndarray], prev_best: float | None, record: bool = True,
                 progress: Progress | None = None, cancel: Cancel | None = None) -> list[Evaluation]: ...

    def close(self) -> None: ...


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


# ---- process pool ------------------------------------------------------------------
def _worker_main(conn, ctx: EvalContext) -> None:  # pragma: no cover - runs in the child
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    ev = EpisodeEvaluator(ctx)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        task, genome, prev_best, record = msg
        conn.send((task, ev.evaluate(genome, prev_best, record)))


class _Worker:
    def __init__(self, ctx: EvalContext, context):
        self.conn, child = context.Pipe()
        self.proc = context.Process(target=_worker_main, args=(child, ctx), daemon=True)
        self.proc.start()
        child.close()
        self.task: int | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except (OSError, EOFError, BrokenPipeError):
            pass
        self.proc.join(timeout=2)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=2)
        self.conn.close()


class ProcessEvaluator:
    """A pool of worker processes, each with its own world (built once)."""

    def __init__(self, ctx: EvalContext, workers: int | None = None):
        self.ctx = ctx
        self.workers = workers or os.cpu_count() or 1
        self._context = mp.get_context("spawn")  # safe beside the server's threads
        self._pool = [_Worker(ctx, self._context) for _ in range(self.workers)]
        self.replaced = 0  # workers that died and were replaced (for tests and logs)

    @property
    def pids(self) -> list[int]:
        return [w.pid for w in self._pool]

    def _replace(self, w: _Worker) -> _Worker:
        try:
            w.proc.join(timeout=1)
            w.conn.close()
        except OSError:
            pass
        nw = _Worker(self.ctx, self._context)
        self._pool[self._pool.index(w)] = nw
        self.replaced += 1
        return nw

    def evaluate(self, genomes, prev_best, record=True, progress=None, cancel=None):
        batch = Batch(len(genomes), prev_best, progress)
        while not batch.finished:
            if cancel is not None and cancel():
                self._drain()
                raise Cancelled()
            for w in self._pool:
                if w.task is None and batch.queue:
                    t = batch.take()
                    try:
                        w.conn.send((t, genomes[t], prev_best, record))
                        w.task = t
                    except (OSError, BrokenPipeError, EOFError):
                        batch.give_back(t)  # the worker is gone: its sentinel will fire
            handles = {}
            for w in self._pool:
                if w.task is not None:
                    handles[w.conn] = w
                    handles[w.proc.sentinel] = w
            if not handles:
                continue
            for h in wait(list(handles), timeout=0.25 if cancel is not None else None):
                w = handles[h]
                if w.task is None:
                    continue  # handled through its other handle
                got = None
                try:
                    if w.conn.poll():
                        got = w.conn.recv()
                except (EOFError, OSError):
                    got = None
                if got is not None:
                    w.task = None
                    batch.result(*got)
                elif not w.proc.is_alive():
                    t, w.task = w.task, None
                    batch.lost(t)
                    self._replace(w)
        return batch.results

    def _drain(self) -> None:
        """Wait for the tasks in flight so the pipes are clean for the next batch."""
        for w in self._pool:
            if w.task is None:
                continue
            try:
                if w.conn.poll(30):
                    w.conn.recv()
                    w.task = None
                    continue
            except (EOFError, OSError):
                pass
            w.task = None
            self._replace(w)

    def close(self) -> None:
        for w in self._pool:
            w.stop()
        self._pool = []

    def __del__(self):  # pragma: no cover
        try:
            self.close()
        except Exception:
            pass


def make_evaluator(backend: str, ctx: EvalContext, workers: int | None = None, address: str | None = None):
    """``serial``, ``process`` (default, one worker per core) or ``ray``."""
    if backend == "serial":
        return SerialEvaluator(ctx)
    if backend == "process":
        return ProcessEvaluator(ctx, workers)
    if backend == "ray":
        from .ray_evaluator import RayEvaluator

        return RayEvaluator(ctx, workers, address)
    raise ValueError(f"unknown backend {backend!r}; choose serial, process or ray")


BACKENDS = ("serial", "process", "ray")

__all__ = ["Evaluator", "SerialEvaluator", "ProcessEvaluator", "make_evaluator", "BACKENDS"]
