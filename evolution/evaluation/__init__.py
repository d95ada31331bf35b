"""Evaluators: simulate a batch of genomes, serially, in a process pool, or on Ray.

* :mod:`.protocol` — the ``Evaluator`` protocol, cancellation, the shared batch bookkeeping;
* :mod:`.serial` — one world in this process;
* :mod:`.pool` — the process pool (the default);
* :mod:`.ray` — the same over a Ray cluster (``ray`` extra);
* :mod:`.factory` — ``make_evaluator(backend, ...)``.
"""
