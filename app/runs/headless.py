"""A stored run driven headless: an evaluator made for its settings, the generation loop to
the run's target (or ``generations`` more), the evaluator closed however it ends. What
``evolab run`` / ``resume``, the benchmarks and the tests do (docs/design.md §12: below the
lab, nothing of the UIs).
"""

from __future__ import annotations

from contextlib import contextmanager
from typing import Iterator

from evolution.evaluation.factory import make_evaluator

from .config import RunConfig
from .runner import Runner, RunListener
from .store import Store

__all__ = ["headless_runner", "run_headless"]


@contextmanager
def headless_runner(store: Store, run_id: int, config: RunConfig | None = None, *, backend: str = "serial",
                    workers: int | None = None, address: str | None = None,
                    listener: RunListener | None = None) -> Iterator[Runner]:
    """A :class:`Runner` of run ``run_id`` on a fresh evaluator (``backend``, ``workers``,
    ``address``: as :func:`evolution.evaluation.factory.make_evaluator`) for ``config``
    (default: the stored one), closed when the block ends."""
    if config is None:
        rec = store.get_run(run_id)
        if rec is None:
            raise KeyError(f"no run {run_id}")
        config = rec.config
    with make_evaluator(backend, config.eval_context(), workers, address) as evaluator:
        yield Runner(store, run_id, evaluator, listener)


def run_headless(store: Store, run_id: int, config: RunConfig | None = None, *, backend: str = "serial",
                 workers: int | None = None, address: str | None = None, generations: int | None = None,
                 listener: RunListener | None = None) -> str:
    """Run ``run_id`` to its target (``generations`` more if given) and close the evaluator;
    the final status (:meth:`Runner.run`). Same seed, same statistics on every backend."""
    with headless_runner(store, run_id, config, backend=backend, workers=workers, address=address,
                         listener=listener) as runner:
        return runner.run(generations)
