"""Lineage: where every head came from, and its ancestor tree.

A head of generation g is the result of two steps (§7.1.3, §6.2):

1. *breeding* made its family's start individual from the heads of generation g − 1 (or an
   earlier generation, for an individual a person marked there): the elite carried over,
   a lottery carry, a human elite or pick, a crossover of two parents (the first-drawn,
   dominant one first), a fresh random genome, or, in generation 0, an initial genome
   (or a fork's or a body edit's copy of another run's individual);
2. the family's *rounds*: either the start individual stayed head, or one of its members
   (start + N(0, σ), §6.2) became head, possibly after mimicking the head (§6.2's
   "successful mime", :attr:`evolution.strategies.family.Generation.learned`).

:class:`Origin` records both for one head, with its parents as (generation, index)
references to stored heads, so :func:`ancestor_tree` can walk back through the store.
Breeding names parents by genome key (:attr:`evolution.individual.Individual.key`, a
content hash), :func:`generation_origins` resolves them to (generation, index).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

__all__ = ["ORIGINS", "Origin", "Ref", "generation_origins", "ancestor_tree", "describe"]

Ref = tuple[int, int]  # (generation, index) of a stored head

#: How a family's start individual came to be (the words breeding already uses, plus
#: "forked" / "remapped" for a fork's first generation, and "sample": a CMA-ES sample, whose
#: parents are the told heads its mean was recombined from, the highest-weighted first).
ORIGINS = ("initial", "elite", "human-elite", "carried", "picked", "child", "random", "forked", "remapped", "sample")
#: Origins that are an unchanged copy of their one parent.
COPIES = ("elite", "human-elite", "carried", "picked", "forked")


@dataclass(frozen=True)
class Origin:
    """Where one head came from.

    ``kind``: how breeding made the family's start individual (:data:`ORIGINS`).
    ``parents``: its parents as stored heads (one for a copy, two for a crossover, the
    dominant parent first; none for initial and random genomes). ``member``: a member of
    the family (start + mutation) became head rather than the start individual;
    ``mimicked``: that member had mimicked the head before winning (§6.2). ``run``: the run
    the parents belong to when not this one (a fork's generation 0).
    """

    kind: str
    parents: tuple[Ref, ...] = ()
    member: bool = False
    mimicked: bool = False
    run: int | None = None

    def __post_init__(self):
        if self.kind not in ORIGINS:
            raise ValueError(f"unknown origin {self.kind!r}; one of {', '.join(ORIGINS)}")
        want = {"child": 2, "initial": 0, "random": 0}.get(self.kind, 1)
        if self.kind == "child" and len(self.parents) == 1:
            want = 1  # a crossover of a pool with one individual (§7.1.3 draws distinct parents)
        if self.kind == "sample" and self.parents:
            want = len(self.parents)  # the μ heads of CMA-ES' weighted recombination
        if len(self.parents) != want and not (self.kind == "remapped" and not self.parents):
            raise ValueError(f"an origin {self.kind!r} has {want} parent(s), got {len(self.parents)}")
        if self.mimicked and not self.member:
            raise ValueError("only a family member can have mimicked its head")
        object.__setattr__(self, "parents", tuple((int(g), int(i)) for g, i in self.parents))

    def to_dict(self) -> dict:
        return {"kind": self.kind, "parents": [list(p) for p in self.parents], "member": self.member,
                "mimicked": self.mimicked, "run": self.run}

    @classmethod
    def from_dict(cls, d: Mapping) -> "Origin":
        return cls(d["kind"], tuple(tuple(p) for p in d.get("parents", ())), bool(d.get("member", False)),
                   bool(d.get("mimicked", False)), d.get("run"))


def _ref(r: Ref) -> str:
    return f"{r[0]}-{r[1]}"


def describe(o: Origin) -> str:
    """One line for the UI, e.g. 'crossover of 3-12 (dominant) and 3-40, then a family
    member that mimicked its head'."""
    p = [_ref(r) for r in o.parents]
    where = f" of run {o.run}" if o.run is not None else ""
    if o.kind in ("initial", "random"):
        text = "initial random genome (§6.2)" if o.kind == "initial" else "fresh random genome"
    elif o.kind == "child":
        text = (f"crossover of {p[0]} (dominant) and {p[1]}{where}" if len(p) == 2
                else f"crossover of {p[0]} with itself{where}")
    elif o.kind == "remapped" and not p:
        text = "remapped onto an edited body"
    elif o.kind == "sample":
        more = f" and {len(p) - 2} more" if len(p) > 2 else ""
        text = (f"a CMA-ES sample around the mean recombined from {', '.join(p[:2])}{more}"
                f" (ranked first){where}")
    else:
        text = {"elite": f"the elite {p[0]}{where}, carried over",
                "human-elite": f"{p[0]}{where}, made elite by a person",
                "carried": f"{p[0]}{where}, carried over by lottery",
                "picked": f"{p[0]}{where}, picked by a person",
                "forked": f"{p[0]}{where}, forked",
                "remapped": f"{p[0]}{where}, remapped onto an edited body"}[o.kind]
    if o.member:
        text += ", then a family member that " + ("mimicked its head and " if o.mimicked else "") + "became head"
    return text


def generation_origins(start_kinds: Sequence[str], start_parents: Sequence[Sequence[str]], start_keys: Sequence[str],
                       head_keys: Sequence[str], learned: Sequence[bool], where: Callable[[str], Ref | None],
                       run: int | None = None) -> list[Origin]:
    """The origin of every head of one generation.

    Per family f: ``start_kinds[f]`` and ``start_parents[f]`` (genome keys, dominant first)
    say how breeding made its start individual, ``start_keys[f]`` is that individual's key;
    ``head_keys[f]`` is the family's head after the rounds and ``learned[f]`` whether a
    mimicking member won (:attr:`evolution.strategies.family.Generation.learned`). ``where(key)`` finds
    the stored head with that genome (newest first), or None.
    """
    n = len(head_keys)
    if not (len(start_kinds) == len(start_parents) == len(start_keys) == len(learned) == n):
        raise ValueError("one start kind, parent list, start key and learned flag per family")
    out = []
    for f in range(n):
        refs = []
        for key in start_parents[f]:
            r = where(key)
            if r is None:
                raise LookupError(f"family {f}: parent {key} is not a stored head")
            refs.append(r)
        member = head_keys[f] != start_keys[f]
        out.append(Origin(start_kinds[f], tuple(refs), member, bool(learned[f]) and member, run))
    return out


def ancestor_tree(lookup: Callable[[int, int], tuple[Origin, dict] | None], generation: int, index: int,
                  depth: int = 2, run: int | None = None) -> dict:
    """The ancestors of head (generation, index), ``depth`` generations of parents deep
    (2: parents and grandparents), as nested dicts for the API::

        {"generation", "index", "origin": Origin.to_dict(), "text": describe(origin),
         **info, "parents": [...same shape...]}

    ``lookup(g, i)`` returns the stored head's Origin and a dict of what to show (fitness,
    outcome, ...), or None when it is not stored (then the node has ``"missing": True``).
    A head reached twice (two paths to one ancestor) is expanded once; the second time
    the node has ``"seen": True``. A fork's generation-0 parents belong to another run
    (``"run"``): they are listed, not expanded, because ``lookup`` is one run's.
    """
    if depth < 0:
        raise ValueError("depth must be >= 0")
    seen: set[Ref] = set()

    def node(g: int, i: int, left: int, run_id: int | None) -> dict:
        d: dict = {"generation": g, "index": i}
        if run_id is not None and run_id != run:
            d["run"] = run_id
            return d
        if (g, i) in seen:
            d["seen"] = True
            return d
        seen.add((g, i))
        got = lookup(g, i)
        if got is None:
            d["missing"] = True
            return d
        origin, info = got
        d.update(info)
        d["origin"] = origin.to_dict()
        d["text"] = describe(origin)
        d["parents"] = [node(pg, pi, left - 1, origin.run if origin.run is not None else run) for pg, pi in
                        origin.parents] if left > 0 else []
        return d

    return node(generation, index, depth, run)
