"""Ray backend: the process pool's protocol over a Ray cluster (``pip install evolab[ray]``).

One actor per worker, each building its world once; one task in flight per actor, results
in batch order, so statistics equal the serial and process backends for a seed. An actor
that dies is replaced and its task sent again (three deaths: the individual is ``failed``).
Without ``address`` a local Ray runtime is started with ``workers`` CPUs; with an address
(the head's ``HOST:PORT`` from ``ray start --head``, ``ray://host:10001`` or ``auto``) the
run uses that cluster — with token authentication (Ray >= 2.61) ``RAY_AUTH_MODE=token``
and ``RAY_AUTH_TOKEN`` set as on its nodes. A cluster that refuses or cannot be reached is
one line (:class:`~evolution.evaluation.protocol.EvaluatorUnavailable`).
"""

from __future__ import annotations

import os

from evolution.evaluation.episode import EpisodeEvaluator, EvalContext
from evolution.evaluation.protocol import Batch, Cancelled, Closing, EvaluatorUnavailable


def _ray():
    try:
        import ray
    except ImportError:  # pragma: no cover - depends on the install
        raise RuntimeError("the ray backend needs Ray: pip install 'evolab[ray]'") from None
    return ray


def _refusal(address: str, e: Exception) -> str:
    first = (str(e).strip().splitlines() or [type(e).__name__])[0].split(". ")[0]
    hint = ("; a cluster with token authentication needs RAY_AUTH_MODE=token and its RAY_AUTH_TOKEN"
            if "auth" in first.lower() else "")
    return f"cannot join the Ray cluster at {address}: {first}{hint}"


class RayEvaluator(Closing):
    def __init__(self, ctx: EvalContext, workers: int | None = None, address: str | None = None):
        ray = _ray()
        self.ctx = ctx
        self.workers = workers or os.cpu_count() or 1
        self._owns_runtime = False
        if not ray.is_initialized():
            if address:
                try:
                    ray.init(address=address, log_to_driver=False)
                except Exception as e:  # refused (authentication), unreachable, not a cluster
                    raise EvaluatorUnavailable(_refusal(address, e)) from None
            else:
                ray.init(num_cpus=self.workers, include_dashboard=False, log_to_driver=False,
                         configure_logging=False)
                self._owns_runtime = True
        self._actor_cls = ray.remote(num_cpus=1, max_restarts=0)(_RayWorker)
        self._actors = [self._actor_cls.remote(ctx) for _ in range(self.workers)]
        self.replaced = 0

    def evaluate(self, genomes, prev_best, record=True, progress=None, cancel=None, pushes=()):
        ray = _ray()
        pushes = tuple(pushes)
        batch = Batch(len(genomes), prev_best, progress)
        running = {}  # future -> (task, actor index)
        idle = list(range(len(self._actors)))
        while not batch.finished:
            while idle and batch.queue:
                a = idle.pop()
                t = batch.take()
                running[self._actors[a].evaluate.remote(genomes[t], prev_best, record, pushes)] = (t, a)
            if cancel is not None and cancel():
                ray.wait(list(running), num_returns=len(running))
                raise Cancelled()
            ready, _ = ray.wait(list(running), num_returns=1, timeout=0.25 if cancel is not None else None)
            for fut in ready:
                t, a = running.pop(fut)
                try:
                    batch.result(t, ray.get(fut))
                except ray.exceptions.RayActorError:
                    self._actors[a] = self._actor_cls.remote(self.ctx)
                    self.replaced += 1
                    batch.lost(t)
                idle.append(a)
        return batch.results

    def close(self) -> None:
        ray = _ray()
        for a in self._actors:
            try:
                ray.kill(a)
            except Exception:
                pass
        self._actors = []
        if self._owns_runtime and ray.is_initialized():
            ray.shutdown()


class _RayWorker:
    def __init__(self, ctx: EvalContext):
        self.ev = EpisodeEvaluator(ctx)

    def pid(self) -> int:
        return os.getpid()

    def evaluate(self, genome, prev_best, record, pushes=()):
        return self.ev.evaluate(genome, prev_best, record, pushes=pushes)
