"""The next generation of heads (§7.1.3) and the human marks that steer it (docs/design.md §7).

Fitness selection: rank the pool; tickets 1 (worst) … N (best); then

* 1 elite — the best head — is carried over unchanged;
* round(30 %) are drawn by lottery *with replacement* and carried over unchanged;
* round(10 %) are fresh random genomes, N(0, 1) per opinion (§6.2) — or the spread the
  run starts from (``sample``: ``EvolutionSettings.init_sigma``, a variant's own);
* the rest are children of two *distinct* lottery-drawn parents: each gene from the
  first-drawn (dominant) parent with p = 0.75, else from the second.

Human marks (§8.1.1, §8.3.1 suggest human evaluation):

* ``favour`` — ranked above every unmarked individual (the most tickets);
* ``elite`` — carried over unchanged, like the elite (taking places from the crossover share);
* ``veto`` — never drawn, never carried over, never the elite.

Marks name individuals, not indices: a mark made on an earlier generation's individual
(while the next one was already being evaluated) brings that individual into the pool of
the next breeding. Pure aesthetic mode (:func:`breed_aesthetic`): the person's picks are
the only parents; fitness does not select.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from evolution.individual import Individual
from evolution.settings import EvolutionSettings
from evolution.strategies.marks import Marks, NoPicks


@dataclass(frozen=True)
class Shares:
    """How many of the next generation's N heads come from each source."""

    elite: int
    carried: int
    random: int
    children: int


def shares(n: int, settings: EvolutionSettings, extra_elites: int = 0) -> Shares:
    """1 elite (+ human elites), round(carry·N) carried, round(random·N) random, rest children.
    Human elites take places from the children first, then from the carried, then random."""
    elite = min(n, 1 + extra_elites)
    carried = round(settings.carry_fraction * n)
    rnd = round(settings.random_fraction * n)
    children = n - elite - carried - rnd
    if children < 0:
        carried += children
        children = 0
        if carried < 0:
            rnd += carried
            carried = 0
    return Shares(elite, carried, max(rnd, 0), children)


def tickets(n: int) -> np.ndarray:
    """Lottery tickets by rank: 1 for the worst … n for the best (§7.1.3)."""
    return np.arange(1, n + 1, dtype=float)


def ranked_pool(heads: list[Individual], marks: Marks | None) -> list[Individual]:
    """Pool for the lottery, worst first: heads (+ marked outsiders) minus vetoed, favoured
    individuals moved to the top ranks; order by fitness (or the taste model's blended score,
    :meth:`Marks.score`), ties keep their order."""
    marks = marks or Marks()
    veto = {i.key for i in marks.veto}
    pool: list[Individual] = []
    seen: set[str] = set()
    for ind in list(heads) + marks.favour + marks.elite:
        if ind.key in veto or ind.key in seen:
            continue
        seen.add(ind.key)
        pool.append(ind)
    fav = {i.key for i in marks.favour}
    # stable sort, best first, then reverse to worst first
    order = sorted(range(len(pool)), key=lambda i: (pool[i].key in fav, marks.score(pool[i])), reverse=True)
    return [pool[i] for i in reversed(order)]


def crossover(a: np.ndarray, b: np.ndarray, dominance: float, rng: np.random.Generator) -> np.ndarray:
    """Each gene from the dominant parent ``a`` with probability ``dominance``, else from ``b``."""
    return np.where(rng.random(a.shape[0]) < dominance, a, b)


def _draw_pair(p: np.ndarray, rng: np.random.Generator) -> tuple[int, int]:
    first = int(rng.choice(len(p), p=p))
    if len(p) == 1:
        return first, first
    q = p.copy()
    q[first] = 0.0
    q /= q.sum()
    return first, int(rng.choice(len(p), p=q))


def breed(
    heads: list[Individual],
    settings: EvolutionSettings,
    rng: np.random.Generator,
    marks: Marks | None = None,
    genome_length: int | None = None,
    sample: Callable[[np.random.Generator], np.ndarray] | None = None,
) -> list[Individual]:
    """The next generation's N = settings.families heads from this generation's heads;
    ``sample(rng)`` draws a fresh random genome (default N(0, 1) per opinion)."""
    n = settings.families
    length = genome_length if genome_length is not None else heads[0].genome.shape[0]
    marks = marks or Marks()
    pool = ranked_pool(heads, marks)
    veto = {i.key for i in marks.veto}
    out: list[Individual] = []
    human_elites = [i for i in marks.elite if i.key not in veto]
    if pool:
        best = max(reversed(pool), key=lambda i: i.fitness)  # fitness elite, favour ignored
        human_elites = [i for i in human_elites if i.key != best.key]
    sh = shares(n, settings, len(human_elites))
    if pool:
        out.append(best.copy_as("elite"))
        out.extend(i.copy_as("human-elite") for i in human_elites[: sh.elite - 1])
        p = tickets(len(pool))
        p /= p.sum()
        for k in rng.choice(len(pool), size=sh.carried, p=p):
            out.append(pool[int(k)].copy_as("carried"))
    n_random = sh.random if pool else n
    for _ in range(n_random):
        out.append(Individual(rng.standard_normal(length) if sample is None else sample(rng), None, "random"))
    if pool:
        for _ in range(sh.children):
            i, j = _draw_pair(p, rng)
            g = crossover(pool[i].genome, pool[j].genome, settings.dominance, rng)
            if settings.model == "ga" and settings.mutation > 0:
                g = g + rng.normal(0.0, settings.mutation, length)
            out.append(Individual(g, None, "child", (pool[i].key, pool[j].key)))
    return out


def breed_aesthetic(
    picks: list[Individual],
    settings: EvolutionSettings,
    rng: np.random.Generator,
    genome_length: int | None = None,
    sample: Callable[[np.random.Generator], np.ndarray] | None = None,
) -> list[Individual]:
    """Pure aesthetic selection: the picks are carried over unchanged and are the only
    parents (equal tickets); children are a 75/25 crossover of two distinct picks (a copy
    when only one was picked) plus N(0, σ) mutation so that no child repeats a parent;
    round(10 %) fresh random genomes keep new material coming."""
    if not picks:
        raise NoPicks("aesthetic selection needs at least one picked individual")
    n = settings.families
    length = genome_length if genome_length is not None else picks[0].genome.shape[0]
    seen: set[str] = set()
    uniq = [p for p in picks if not (p.key in seen or seen.add(p.key))]
    out = [p.copy_as("picked") for p in uniq[:n]]
    n_random = min(round(settings.random_fraction * n), n - len(out))
    p = np.full(len(uniq), 1.0 / len(uniq))
    sigma = settings.mutation if settings.mutation > 0 else 0.1
    for _ in range(n - len(out) - n_random):
        i, j = _draw_pair(p, rng)
        g = crossover(uniq[i].genome, uniq[j].genome, settings.dominance, rng)
        out.append(Individual(g + rng.normal(0.0, sigma, length), None, "child", (uniq[i].key, uniq[j].key)))
    for _ in range(n_random):
        out.append(Individual(rng.standard_normal(length) if sample is None else sample(rng), None, "random"))
    return out
