"""Search strategies behind one ask/tell seam; a strategy's state is its checkpoint.

* :mod:`.family` — the thesis' family/mimicry model (§6.2) and the plain GA;
* :mod:`.breeding` — the next generation of heads (§7.1.3);
* :mod:`.cmaes` — CMA-ES (Hansen's ``cma``);
* :mod:`.marks` — the human marks the strategies honour;
* :mod:`.factory` — ``make_strategy`` and the ``Strategy`` protocol.
"""
