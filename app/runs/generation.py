"""One generation's evaluation, the step a run's loop and a fork's first population share
(docs/design.md §12): the strategy's ask/tell rounds on an evaluator, the heads' drawable
frames, the statistics and the elite, ready for one commit; and the heads' lineage as stored.
"""

from __future__ import annotations

import time
from typing import Callable, NamedTuple

import numpy as np

from evolution.evaluation.episode import EpisodeEvaluator
from evolution.evaluation.fitness import training_pushes
from evolution.evaluation.protocol import Cancel, Evaluator
from evolution.individual import Individual
from evolution.lineage import ORIGINS, generation_origins
from evolution.strategies.family import Generation

from .config import RunConfig
from .records import GenerationStats
from .store import Store

Counted = Callable[[int, int], None]  # (evaluations done in the generation, expected in all)


class Evaluated(NamedTuple):
    """A generation simulated to its end: its heads (frames attached), statistics, elite."""

    heads: list[Individual]
    record: GenerationStats
    elite: int


def evaluate_generation(gen: Generation, evaluator: Evaluator, local: EpisodeEvaluator, generation: int, *,
                        t0: float, prev_best: float | None, null_fitness: float | None, mode: str,
                        on_round: Counted | None = None, on_progress: Counted | None = None,
                        cancel: Cancel | None = None, pushes: tuple = ()) -> Evaluated:
    """Run ``gen``'s rounds on ``evaluator`` (``prev_best``: the fitness the episodes compare
    with, docs/design.md §5), attach the heads' poses with ``local`` and compute the statistics (``seconds``
    from ``t0``). ``on_round`` is told when a round starts, ``on_progress`` after each
    evaluation; ``cancel`` abandons the batch (``Cancelled``); ``pushes``: the generation's
    training pushes, the same for every episode (:func:`generation_pushes`)."""
    families, members = len(gen.families), gen.members
    done_before = 0
    while not gen.done:
        batch = gen.ask()
        remaining = (gen.rounds - gen.round) * families * (members - 1)
        expected = done_before + len(batch) + remaining
        if on_round is not None:
            on_round(done_before, expected)
        progress = None if on_progress is None else (
            lambda done, total, _base=done_before, _exp=expected: on_progress(_base + done, _exp))
        gen.tell(evaluator.evaluate([i.genome for i in batch], prev_best, True, progress, cancel, pushes=pushes))
        done_before += len(batch)
    heads = gen.heads
    for h in heads:  # drawable poses for the heads only (the scene, the elite's replay)
        local.attach_frames(h.evaluation)
        h.evaluation.positions = None
    stats = gen.stats()
    elite = int(np.argmax([h.fitness for h in heads]))
    stats.update(
        seconds=time.perf_counter() - t0,
        null_fitness=null_fitness,
        prev_best=prev_best,
        elite_index=elite,
        mode=mode,  # the mode it was bred with (switching during a generation changes the next)
        head_changes=sum(gen.head_changes),
    )
    return Evaluated(heads, GenerationStats(generation=generation, **stats), elite)


def generation_pushes(config: RunConfig, state: dict) -> tuple:
    """The training pushes of the generation bred from the strategy state ``state`` (the
    previous generation's checkpoint, or the strategy's initial state): ``()`` unless the
    run's fitness asks for them (:func:`evolution.evaluation.fitness.training_pushes`)."""
    physics = config.physics
    return training_pushes(config.fitness, state["rng"], physics.episode_steps * physics.control_dt)


def stored_lineage(store: Store, run_id: int, g: int, prev_heads: list[Individual] | None,
                   starts: list[Individual], gen: Generation) -> list[dict] | None:
    """Each head's origin with its parents as stored heads (the store's lineage); None for a
    strategy whose individuals are not bred from parents (CMA-ES samples)."""
    if any(s.origin not in ORIGINS for s in starts):
        return None
    prev = {h.key: (g - 1, i) for i, h in reversed(list(enumerate(prev_heads or [])))}
    try:
        origins = generation_origins([s.origin for s in starts], [s.parents for s in starts],
                                     [s.key for s in starts], [h.key for h in gen.heads], gen.learned,
                                     lambda k: prev.get(k) or store.find_head(run_id, k, g))
    except (LookupError, ValueError):  # a parent that is not a stored head: nothing half-true is stored
        return None
    return [o.to_dict() for o in origins]
