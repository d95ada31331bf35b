"""The process pool: one ``spawn``-ed worker process per core, each building its world once.

One task in flight per worker. A worker that dies is replaced and its task sent again (a
task that kills three workers is recorded as ``failed``). Hand-written on purpose:
``concurrent.futures.ProcessPoolExecutor`` does neither — one dead worker breaks the whole
pool (``BrokenProcessPool``) and the tasks in flight are lost, not re-sent — and
``multiprocessing.Pool`` replaces a dead worker but its task never completes (the result
waits forever). Neither keeps a world built once per worker across tasks as these do.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from multiprocessing import resource_tracker
from multiprocessing.connection import wait

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.protocol import Batch, Cancelled, Closing


# ---- process pool ------------------------------------------------------------------
def start_with_sigint_blocked(proc) -> None:
    """``proc.start()`` with SIGINT blocked in the child from its first instruction: a Ctrl-C
    in a terminal reaches the whole process group, and a child still importing its modules
    would print a KeyboardInterrupt traceback (the parent decides when workers stop). The
    calling thread blocks SIGINT while ``start()`` runs and the spawned child inherits the
    mask across its exec; blocked, not ignored, so a Ctrl-C meanwhile is not lost for the
    parent: it is delivered when the mask is lifted (or at once to another of its threads).
    multiprocessing's resource tracker, which ``start()`` launches the first time, unblocks
    SIGINT in the calling thread after starting itself: it is started first."""
    resource_tracker.ensure_running()
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        proc.start()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _worker_main(conn, ctx: EvalContext) -> None:  # pragma: no cover - runs in the child
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when workers stop
    ev = EpisodeEvaluator(ctx)
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        task, genome, prev_best, record, pushes = msg
        conn.send((task, ev.evaluate(genome, prev_best, record, pushes=pushes)))


class _Worker:
    def __init__(self, ctx: EvalContext, context):
        self.conn, child = context.Pipe()
        self.proc = context.Process(target=_worker_main, args=(child, ctx), daemon=True)
        start_with_sigint_blocked(self.proc)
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


class ProcessEvaluator(Closing):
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

    def evaluate(self, genomes, prev_best, record=True, progress=None, cancel=None, pushes=()):
        batch = Batch(len(genomes), prev_best, progress)
        pushes = tuple(pushes)
        while not batch.finished:
            if cancel is not None and cancel():
                self._drain()
                raise Cancelled()
            for w in self._pool:
                if w.task is None and batch.queue:
                    t = batch.take()
                    try:
                        w.conn.send((t, genomes[t], prev_best, record, pushes))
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
