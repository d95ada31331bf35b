"""Choosing an evaluator by name: serial, process (the default) or Ray."""

from __future__ import annotations

from evolution.evaluation.episode import EvalContext

BACKENDS = ("serial", "process", "ray")


def make_evaluator(backend: str, ctx: EvalContext, workers: int | None = None, address: str | None = None):
    """``serial``, ``process`` (default, one worker per core) or ``ray``; a context manager
    (``with make_evaluator(...) as ev:`` closes it at the end of the block)."""
    if backend == "serial":
        from evolution.evaluation.serial import SerialEvaluator

        return SerialEvaluator(ctx)
    if backend == "process":
        from evolution.evaluation.pool import ProcessEvaluator

        return ProcessEvaluator(ctx, workers)
    if backend == "ray":
        from evolution.evaluation.ray import RayEvaluator

        return RayEvaluator(ctx, workers, address)
    raise ValueError(f"unknown backend {backend!r}; choose {', '.join(BACKENDS)}")
