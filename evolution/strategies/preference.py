"""A model of a person's taste in gaits, and the ranking it gives a generation (docs/design.md §10).

The thesis twice saw its fitness discard individuals a person judged better (§8.1.1, §8.3.1)
and proposed human evaluation. A pick that only re-orders one generation moves little: with
λ = 16 samples a favour is one vote among sixteen and is forgotten at the next breeding. Here
a person's actions train a *model* of their taste on the style measures of the episodes
(:data:`STYLE_KEYS`, :mod:`sim.measure`), and the model ranks every later generation:

* **features** — each generation's style measures standardised within that generation
  (z-scores over its eligible heads; a missing measure is 0, the generation's mean), so a
  preference says "more knee than the others", wherever the population has got to;
* **comparisons** — a pairwise answer "A better than B" (``same``: half a win each way); a
  favour of A is A better than every other eligible head of its generation;
* **Bradley–Terry** — P(A ≻ B) = σ(β·(z_A − z_B)); β maximises the comparisons' weighted
  log-likelihood with a Gaussian prior (L2, :data:`PRIOR`) by Newton's method (a dozen
  11 × 11 solves: hand-written, no optimiser library needed for a convex problem this small,
  and bit-reproducible for the checkpoint);
* **standing preferences** — *more like this* on A adds A's direction (unit length: the
  measures where A stands out from its generation by more than :data:`DISTINCT` SD, or all
  of ẑ_A if it stands out in none) × :data:`STANDING` to β until cleared, *less like this*
  subtracts it: a person states a direction once instead of re-picking every generation;
* **the blend** — a head's score is (1 − w)·fitness rank + w·utility rank (ranks as
  fractions in [0, 1]); w = 0 is fitness alone, w = 1 the model alone. A head that is not
  *eligible* (it fell: its style describes a fall, not a gait) has the lowest utility rank.
* **the pull** (:func:`taste_pull`, CMA-ES) — re-ranking alone moves the search's centre by
  at most its own step size per generation, and the walk preset's knees start within a
  few degrees of straight; so the model's utility also moves the centre: the direction in
  gene space is the correlation of each gene with the utility over the upright heads of
  the latest :data:`PULL_GENERATIONS` generations (each generation centred on itself: an
  evolution-strategy gradient estimate), soft-thresholded at :data:`SIGNIFICANT` standard
  errors (with ~50 heads and ~90 genes most chance correlations would otherwise outweigh
  the few genes that make the style), and the step is w · :data:`PULL` long measured in
  the search's own spread (each gene's step is its share of the direction times that
  gene's spread over the heads: a natural-gradient step). Fitness still ranks the samples
  around the moved centre, which keeps the walk.

:func:`informative_pair` chooses the next "A or B" question: before any answer the two heads
farthest apart in style among the fitter half; afterwards the pair the model finds closest in
utility relative to their distance in style.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from evolution.evaluation.fitness import Outcome
from evolution.individual import Individual

from sim.measure import STYLE_KEYS, Style

PRIOR = 1.0  # L2 precision of β's Gaussian prior (per standardised style unit)
PULL = 1.0  # the search's spreads per generation its centre moves along the taste at weight 1 (taste_pull)
PULL_GENERATIONS = 4  # the latest generations whose heads estimate the taste's direction in gene space
KEEP = 0.8  # the pull waits while the newest generation's best fitness is below this fraction of the run's best
SIGNIFICANT = 2.0  # a gene's correlation with the utility counts beyond this many standard errors (1/√n)
STANDING = 2.0  # utility per standardised unit along a standing preference's direction
DISTINCT = 1.0  # a standing preference keeps the part of a head's style beyond this many SD of its generation
NEWTON_STEPS = 25


def style_matrix(styles: list[Style | dict | None]) -> np.ndarray:
    """(n, k) raw style values, NaN where missing (no style, or a measure the body lacks)."""
    out = np.full((len(styles), len(STYLE_KEYS)), np.nan)
    for i, s in enumerate(styles):
        if isinstance(s, Style):
            s = s.to_dict()
        if s:
            for k, key in enumerate(STYLE_KEYS):
                v = s.get(key)
                if v is not None and math.isfinite(v):
                    out[i, k] = float(v)
    return out


def standardise(raw: np.ndarray, eligible: np.ndarray) -> np.ndarray:
    """z-scores per measure over the eligible rows (all rows get them; NaN and a constant
    measure give 0)."""
    z = np.zeros_like(raw)
    rows = raw[eligible] if eligible.any() else raw
    for k in range(raw.shape[1]):
        col = rows[:, k]
        col = col[np.isfinite(col)]
        if len(col) < 2:
            continue
        mu, sd = float(col.mean()), float(col.std())
        if sd <= 1e-12:
            continue
        zk = (raw[:, k] - mu) / sd
        z[:, k] = np.where(np.isfinite(zk), zk, 0.0)
    return z


def fit_bradley_terry(diffs: np.ndarray, weights: np.ndarray, prior: float = PRIOR) -> np.ndarray:
    """β maximising Σ wᵢ log σ(β·dᵢ) − prior/2 |β|² (dᵢ = z_better − z_worse)."""
    k = diffs.shape[1] if diffs.ndim == 2 else len(STYLE_KEYS)
    beta = np.zeros(k)
    if len(diffs) == 0:
        return beta
    for _ in range(NEWTON_STEPS):
        m = diffs @ beta
        p = 0.5 * (1.0 + np.tanh(0.5 * m))  # σ(m), overflow-free
        grad = diffs.T @ (weights * (1.0 - p)) - prior * beta
        hess = (diffs * (weights * p * (1.0 - p))[:, None]).T @ diffs + prior * np.eye(k)
        step = np.linalg.solve(hess, grad)
        beta = beta + step
        if float(np.max(np.abs(step))) < 1e-10:
            break
    return beta


@dataclass
class Taste:
    """What a person has said, in standardised style space: comparisons and standing
    directions (by label, e.g. "4-3" for individual 3 of generation 4, so a clear removes one).
    Its dict form is part of the run's checkpoint (the model's state)."""

    diffs: list[np.ndarray] = field(default_factory=list)
    weights: list[float] = field(default_factory=list)
    directions: dict[str, np.ndarray] = field(default_factory=dict)  # label -> signed unit vector

    def compare(self, z_better: np.ndarray, z_worse: np.ndarray, same: bool = False) -> None:
        d = np.asarray(z_better, float) - np.asarray(z_worse, float)
        if same:  # a tie: half a win each way (its only effect is to pull β towards 0 along d)
            self.diffs += [d, -d]
            self.weights += [0.5, 0.5]
        else:
            self.diffs.append(d)
            self.weights.append(1.0)

    def favour(self, z: np.ndarray, index: int, eligible: np.ndarray) -> None:
        """Individual ``index`` better than every other eligible head of its generation."""
        for j in np.flatnonzero(eligible):
            if j != index:
                self.compare(z[index], z[j])

    def stand(self, label: str, z_of: np.ndarray, sign: float) -> None:
        """A standing preference along what sets this head apart (sign +1 more, −1 less):
        its standardised style soft-thresholded at :data:`DISTINCT` (the measures in which it
        stands out from its generation; one example cannot say which of its measures is
        liked, and the ones where it is ordinary are most likely not), or, for a head
        ordinary in every measure, its whole standardised style."""
        z = np.asarray(z_of, float)
        distinct = np.sign(z) * np.maximum(np.abs(z) - DISTINCT, 0.0)
        d = distinct if float(np.linalg.norm(distinct)) > 1e-12 else z
        n = float(np.linalg.norm(d))
        if n > 1e-12:
            self.directions[label] = sign * d / n

    def unstand(self, label: str) -> bool:
        return self.directions.pop(label, None) is not None

    def __bool__(self) -> bool:
        return bool(self.diffs or self.directions)

    def beta(self) -> np.ndarray:
        """The utility weights: the Bradley–Terry fit plus the standing directions."""
        k = len(STYLE_KEYS)
        b = fit_bradley_terry(np.array(self.diffs).reshape(-1, k), np.array(self.weights))
        for label in sorted(self.directions):
            b = b + STANDING * self.directions[label]
        return b

    def copy(self) -> "Taste":
        return Taste(list(self.diffs), list(self.weights), dict(self.directions))

    def to_dict(self) -> dict:
        return {"keys": list(STYLE_KEYS), "diffs": [d.tolist() for d in self.diffs], "weights": list(self.weights),
                "directions": {k: v.tolist() for k, v in self.directions.items()}}

    @classmethod
    def from_dict(cls, d: dict | None) -> "Taste":
        if not d:
            return cls()
        return cls([np.array(x, float) for x in d["diffs"]], [float(w) for w in d["weights"]],
                   {k: np.array(v, float) for k, v in d["directions"].items()})


def rank_fraction(values: np.ndarray, tiebreak: np.ndarray) -> np.ndarray:
    """Each value's rank as a fraction in [0, 1] (1 = the largest); ties by ``tiebreak``."""
    n = len(values)
    if n <= 1:
        return np.ones(n)
    order = np.lexsort((tiebreak, values))  # ascending: values first, then tiebreak
    r = np.empty(n)
    r[order] = np.arange(n) / (n - 1)
    return r


def blended_scores(fitness: np.ndarray, utility: np.ndarray, eligible: np.ndarray, weight: float) -> np.ndarray:
    """(1 − w)·fitness rank + w·utility rank, ineligible heads last in utility."""
    fitness = np.asarray(fitness, float)
    u = np.array(utility, float)
    if eligible.any():
        u[~eligible] = u[eligible].min() - 1.0
    rf = rank_fraction(fitness, np.zeros(len(fitness)))
    ru = rank_fraction(u, fitness)
    return (1.0 - weight) * rf + weight * ru


def informative_pair(z: np.ndarray, fitness: np.ndarray, eligible: np.ndarray,
                     beta: np.ndarray) -> tuple[int, int] | None:
    """The next "A or B" question among the eligible heads (fitter half first), or None."""
    idx = np.flatnonzero(eligible)
    if len(idx) < 2:
        idx = np.argsort(-np.asarray(fitness, float), kind="stable")[:max(2, len(fitness))]
        if len(idx) < 2:
            return None
    idx = idx[np.argsort(-np.asarray(fitness, float)[idx], kind="stable")]
    pool = idx[: max(2, (len(idx) + 1) // 2)] if len(idx) > 3 else idx
    u = z @ beta
    best, pair = None, None
    for a_pos, a in enumerate(pool):
        for b in pool[a_pos + 1:]:
            dist = float(np.linalg.norm(z[a] - z[b]))
            if not np.any(beta):
                key = -dist  # no answer yet: the most different pair
            else:
                key = abs(float(u[a] - u[b])) / (dist + 1e-9)  # the model undecided, the styles apart
            if best is None or key < best:
                best, pair = key, (int(a), int(b))
    return pair


# ---- from what a person said about stored individuals to a ranking --------------------------
SAID = ("favour", "more", "less", "clear", "better", "same")


@dataclass(frozen=True)
class Said:
    """One thing a person said: a mark (favour, more, less) on individual ``index`` of
    ``generation``, or a pairwise answer on it and ``other`` (better: it beat ``other``)."""

    kind: str
    generation: int
    index: int
    other: int = -1


def features(inds: list[Individual]) -> tuple[np.ndarray, np.ndarray]:
    """A generation's standardised style (n, k) and which heads are eligible (did not fall)."""
    eligible = np.array([i.evaluation is not None and i.evaluation.outcome == Outcome.COMPLETED for i in inds],
                        dtype=bool)
    raw = style_matrix([i.evaluation.style if i.evaluation is not None else None for i in inds])
    return standardise(raw, eligible), eligible


def apply_said(taste: Taste, said: list[Said], heads_of: Callable[[int], list[Individual]]) -> None:
    """Add these statements (in order) to ``taste``, reading each generation's heads once.
    A ``clear`` removes the standing preference of that individual, if it has one."""
    seen: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    def gen(g: int):
        if g not in seen:
            seen[g] = features(heads_of(g))
        return seen[g]

    for s in said:
        label = f"{s.generation}-{s.index}"
        if s.kind == "clear":
            taste.unstand(label)
            continue
        z, eligible = gen(s.generation)
        if not 0 <= s.index < len(z) or (s.other >= 0 and not s.other < len(z)):
            continue
        if s.kind in ("favour", "more"):
            taste.favour(z, s.index, eligible)
        if s.kind in ("more", "less"):
            taste.stand(label, z[s.index], 1.0 if s.kind == "more" else -1.0)
        elif s.kind in ("better", "same"):
            taste.compare(z[s.index], z[s.other], same=s.kind == "same")


def steer(groups: list[list[Individual]], taste: Taste, weight: float) -> dict[str, float]:
    """The blended score (:func:`blended_scores`) of every individual of ``groups`` (each group
    one generation's individuals, standardised together), ranked jointly; {} without a taste."""
    if not taste or weight <= 0.0:
        return {}
    beta = taste.beta()
    inds, zs, els = [], [], []
    for group in groups:
        if group:
            z, eligible = features(group)
            inds += group
            zs.append(z)
            els.append(eligible)
    if not inds:
        return {}
    z, eligible = np.concatenate(zs), np.concatenate(els)
    scores = blended_scores(np.array([i.fitness for i in inds]), z @ beta, eligible, weight)
    return {i.key: float(s) for i, s in zip(inds, scores)}


def _gene_direction(ys: list[np.ndarray], vs: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray] | None:
    """Each gene's correlation with a value over groups already centred on their own means,
    soft-thresholded at :data:`SIGNIFICANT` standard errors (1/√n), and each gene's spread
    over those groups; None if nothing is left."""
    if not ys or sum(len(v) for v in vs) < 4:
        return None
    y, v = np.concatenate(ys), np.concatenate(vs)
    sd_y, sd_v = np.sqrt((y * y).mean(axis=0)), float(np.sqrt((v * v).mean()))
    if sd_v <= 1e-12:
        return None
    c = (v @ y) / len(v) / (np.where(sd_y > 1e-12, sd_y, np.inf) * sd_v)
    g = np.sign(c) * np.maximum(np.abs(c) - SIGNIFICANT / math.sqrt(len(v)), 0.0)  # noise (~1/√n) shrunk away
    return (g, sd_y) if float(np.linalg.norm(g)) > 1e-12 else None


def taste_pull(groups: list[list[Individual]], taste: Taste, weight: float, step: float = PULL,
               best: float | None = None) -> np.ndarray | None:
    """The step that moves a search's centre along the taste's utility, estimated from
    ``groups`` (each one generation's individuals, the newest first; each generation centred
    on its own mean genome, utility and fitness). It is ``weight · step`` long in the
    search's own spread: each gene moves by its share of the direction times its spread
    over the upright heads (a natural-gradient step: a gene the search spreads widely — the
    arms' — moves as far in its units as a narrowly spread one — a leg's — does in its own).

    The taste's direction comes from the upright heads (a fallen head's style describes a
    fall); the fitness's from every head with a finite fitness. Where the two disagree, the
    part of the taste's step that goes against the fitness is shortened by ``1 − weight``
    (at weight 1 the taste alone decides; at 0.5 a taste straight against the fitness
    moves half as far). None without a taste, a
    weight, a gene clearly linked to the utility, or two upright heads in the newest
    generation (a population that has stopped standing is not pulled further), and while the
    newest generation's best fitness is below :data:`KEEP` of ``best`` (the run's best so
    far; default the best of ``groups``): the taste has cost the walk, and the search wins it
    back before the next step (a rule for a positive best, as the walking fitness's is)."""
    if not taste or weight <= 0.0 or not groups:
        return None
    beta = taste.beta()
    if not np.any(beta):
        return None
    bests = [max(i.fitness for i in g) for g in groups if g]
    best = max([*bests, *([] if best is None else [best])], default=0.0)
    if groups[0] and bests and best > 0 and bests[0] < KEEP * best:
        return None  # the taste cost the fitness: let the search win it back first
    ys, us, yf, fs = [], [], [], []
    for n, group in enumerate(groups):
        if not group:
            continue
        z, eligible = features(group)
        idx = np.flatnonzero(eligible)
        if n == 0 and len(idx) < 2:
            return None
        genomes = np.array([i.genome for i in group], float)
        fit = np.array([i.fitness for i in group], float)
        ok = np.isfinite(fit)
        if ok.sum() >= 2:
            yf.append(genomes[ok] - genomes[ok].mean(axis=0))
            fs.append(fit[ok] - fit[ok].mean())
        if len(idx) < 2:
            continue
        u = z[idx] @ beta
        ys.append(genomes[idx] - genomes[idx].mean(axis=0))
        us.append(u - u.mean())
    taste_dir = _gene_direction(ys, us)
    if taste_dir is None:
        return None
    g, spread = taste_dir
    length = weight * step / float(np.linalg.norm(g))
    fit_dir = _gene_direction(yf, fs)
    if fit_dir is not None:
        f = fit_dir[0] / np.linalg.norm(fit_dir[0])
        g = g - (1.0 - min(weight, 1.0)) * min(float(g @ f), 0.0) * f
    return length * g * spread if float(np.linalg.norm(g)) > 1e-12 else None
