"""CMA-ES (Hansen's ``cma`` library) behind the strategy seam of :mod:`.strategy`.

A generation is one CMA-ES iteration: ``ask`` λ = ``families`` genomes, evaluate them,
and — at the *next* generation's start, when the human marks on them are known — ``tell``
their ranking. The search starts at the all-zero genome (the thesis networks' zero
output; the cpg/hybrid ``hold``), or at ``EvolutionSettings.start`` (a genome remapped onto
the run's body: ``evolab run --from-genome``), with step size σ₀ = the variant's initial spread
(``EvolutionSettings.init_sigma``) and each gene's relative share of it
(``CMA_stds``). Genomes longer than ``cma_full_max`` use the separable CMA-ES (a diagonal
covariance, ``CMA_diagonal``: linear cost per sample; the thesis networks and the hybrid
have thousands of opinions).

Determinism: ``cma`` samples through its ``randn`` option, which here is a
:class:`Normal` drawing from the strategy's own seeded ``numpy`` Generator, never from
numpy's global RNG (``cma`` still touches the global RNG in one place, a stochastic
rounding of the number of mirrored samples, which is 0 here: it cannot change a
result). Statistics are therefore a function of the seed, whatever the backend and the
number of workers.

State (the checkpoint): the Generator's state (JSON) and the ``CMAEvolutionStrategy``
object, without what ask/tell only write (:data:`_WRITE_ONLY`), as a base64 zlib pickle, with its mean and σ alongside in plain numbers for
people reading the store. The pickle is written and read only by this program, from
its own store; it carries no sampler state (that is the JSON RNG), so a resumed run
continues bit for bit.

Human marks (docs/design.md §7) in CMA-ES terms:

* ``favour`` — ranked above every unmarked individual in the tell (the largest
  recombination weights: CMA-ES moves towards it); a favoured individual of an earlier
  generation takes the place of the worst-ranked one;
* ``elite`` — injected unchanged into the next population (``inject``), evaluated
  again with it;
* ``veto`` — ranked last: never a parent, and with CMA-ES's active covariance update
  its direction is actively made less likely. A veto on an individual of an earlier
  generation has nothing left to act on;
* aesthetic mode — the picks (favoured and made-elite) are the whole population CMA-ES
  learns from (repeated to λ, in pick order): fitness does not select;
* the taste model (docs/design.md §10) — ranks the unmarked by its blend of fitness and
  utility (``Marks.steer``), and after the tell moves the mean by ``Marks.pull``.
"""

from __future__ import annotations

import base64
import pickle
import warnings
import zlib

import numpy as np

from evolution.genome import GenomeSpace, new_rng, rng_from, unpack_genome
from evolution.individual import Individual
from evolution.settings import EvolutionSettings
from evolution.strategies.family import Generation
from evolution.strategies.marks import Marks, NoPicks

_WRITE_ONLY = ("ary", "_tell2_args", "pop_sorted")
"""Attributes of ``cma.CMAEvolutionStrategy`` (cma 4) that ask/tell write and neither reads
back (the last samples, a copy of tell's arguments, the sorted population): not stored.
With them and the archive of sent solutions (rebuilt from the heads before the tell) the
separable CMA-ES of a humanoid network pickled to ~50 MB per generation; without, the state
is the distribution itself (mean, paths, step sizes, diagonal). Every generation's state
round-trips through the stored form, so an uninterrupted run and a resumed one (or a fork)
see exactly the same optimiser."""


class Normal:
    """``cma``'s ``randn(lam, n)``, drawn from a numpy Generator the strategy owns (not
    pickled with the optimiser: the Generator's state is the JSON part of the state)."""

    def __init__(self, rng: np.random.Generator | None = None):
        self.rng = rng

    def __call__(self, lam: int, n: int) -> np.ndarray:
        return self.rng.standard_normal((lam, n))

    def __getstate__(self):
        return {}

    def __setstate__(self, state):
        self.rng = None


def _cma():
    with warnings.catch_warnings():  # "could not import matplotlib": plotting is not used
        warnings.simplefilter("ignore")
        import cma
    return cma


class CmaesStrategy:
    takes_pull = True  # the taste moves the centre after the tell (docs/design.md §10)

    def __init__(self, settings: EvolutionSettings, space: GenomeSpace):
        self.settings = settings
        self.space = space
        self.separable = space.length > settings.cma_full_max

    # ---- state ------------------------------------------------------------------------
    def init(self, seed: int) -> dict:
        cma = _cma()
        rng = new_rng(seed)
        opts = {
            "popsize": self.settings.families,
            "randn": Normal(rng),
            "CMA_diagonal": self.separable,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
        }
        if self.space.scale is not None:
            opts["CMA_stds"] = list(map(float, self.space.scale))
        es = cma.CMAEvolutionStrategy(self._start(), self.space.sigma, opts)
        return self._state(es, rng)

    def _start(self) -> np.ndarray:
        """The initial mean: the settings' start genome, else all zero."""
        if self.settings.start is None:
            return np.zeros(self.space.length)
        x0 = unpack_genome(self.settings.start)
        if x0.shape != (self.space.length,):
            raise ValueError(f"the start genome has {x0.shape[0]} genes, this run's genome {self.space.length}")
        return x0

    def _state(self, es, rng) -> dict:
        for name in _WRITE_ONLY:
            setattr(es, name, None)
        if es.gp.isidentity:  # the asked population's genotypes are its phenotypes: the heads
            es.sent_solutions = type(es.sent_solutions)()
        blob = zlib.compress(pickle.dumps(es, protocol=pickle.HIGHEST_PROTOCOL), 6)
        return {
            "rng": rng.bit_generator.state,
            "cmaes": {
                "pickle": base64.b64encode(blob).decode("ascii"),
                "iteration": int(es.countiter),
                "evaluations": int(es.countevals),
                "sigma": float(es.sigma),
                "mean": [float(x) for x in es.mean],
                "separable": self.separable,
            },
        }

    def _restore(self, state: dict):
        rng = rng_from(state)
        _cma()
        es = pickle.loads(zlib.decompress(base64.b64decode(state["cmaes"]["pickle"])))
        es.opts["randn"].rng = rng
        return es, rng

    # ---- one generation ------------------------------------------------------------------
    def generation(self, state: dict, heads: list[Individual] | None, marks: Marks, mode: str):
        es, rng = self._restore(state)
        elites: list[Individual] = []
        parents: tuple[str, ...] = ()  # the told heads the new mean is recombined from, best first (lineage)
        if heads is not None:
            if es.gp.isidentity:  # what ask archived and _state dropped: the population it sent
                for h in heads:
                    es.sent_solutions.insert(h.genome, geno=h.genome, iteration=es.countiter)
            told, ranks = self._ranking(heads, marks, mode)
            solutions = [i.genome for i in told]
            parents = tuple(dict.fromkeys(i.key for i in told[: es.sp.weights.mu]))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                es.tell(solutions, ranks)
            if marks.pull is not None:  # the taste moves the centre
                if len(marks.pull) != len(es.mean):
                    raise ValueError(f"a pull of {len(marks.pull)} genes for a mean of {len(es.mean)}")
                es.mean = es.mean + np.asarray(marks.pull, float)
            if mode == "fitness":
                veto = {i.key for i in marks.veto}
                seen: set[str] = set()
                for e in marks.elite:
                    if e.key not in veto and e.key not in seen:
                        seen.add(e.key)
                        elites.append(e)
                elites = elites[: self.settings.families - 1]
                if elites:
                    es.inject([e.genome for e in elites], force=True)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            xs = es.ask()
        pop = []
        for k, x in enumerate(xs):
            if k < len(elites):  # injected: the very genome, not its round trip through cma
                pop.append(Individual(elites[k].genome.copy(), None, "human-elite", (elites[k].key,)))
            else:
                pop.append(Individual(np.array(x, dtype=np.float64), None, "initial" if heads is None else "sample",
                                      parents))
        gen = Generation(pop, self.settings, rng, 1, 1)
        return gen, self._state(es, rng)

    def _ranking(self, heads: list[Individual], marks: Marks, mode: str):
        """The told individuals and their ranks (0 = best: ``cma`` minimises), marks applied."""
        lam = len(heads)
        if mode == "aesthetic":
            picks = list(marks.favour) + list(marks.elite)
            if not picks:
                raise NoPicks("aesthetic mode: favour (pick) at least one individual, then breed")
            return [picks[k % len(picks)] for k in range(lam)], list(range(lam))
        fav = {i.key for i in marks.favour}
        veto = {i.key for i in marks.veto}
        keyed = {h.key for h in heads}

        def order(i: Individual):
            cls = 0 if i.key in fav else (2 if i.key in veto else 1)
            return cls, -marks.score(i)

        pop = sorted(heads, key=order)  # stable: ties keep the population's order
        outsiders = [i for i in marks.favour if i.key not in keyed and i.key not in veto][:lam // 2]
        if outsiders:  # favoured from an earlier generation: they replace the worst-ranked
            pop = sorted(outsiders, key=order) + pop[: lam - len(outsiders)]
            pop = sorted(pop, key=order)
        return pop, list(range(len(pop)))
