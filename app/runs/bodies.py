"""The bundled body files and genomes, and how their names resolve.

The bodies and the bundled walker genome (``walker.genome.json``: the best evolved walker)
ship inside the package (``app/runs/bundled/``: the repository's ``bodies/``
directory, linked in the checkout and copied into a wheel as package data), found with
:mod:`importlib.resources`, so an installed evolab finds them wherever it runs.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

from sim.body import Body
from sim.parser import load_body as parse_file

BUNDLED = Path(str(files(__package__) / "bundled"))
BUNDLED_WALKER = BUNDLED / "walker.genome.json"
"""The best evolved walker of the humanoid (``bodies/walker.genome.json`` in the checkout)."""


def resolve_body(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else the bundled ``<name>.body`` (so ``--body quadruped``
    works), else the path as given (reading it then reports that it cannot be read)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    if p.parent == Path("."):  # a bare name
        for cand in (BUNDLED / p.name, BUNDLED / f"{p.name}.body"):
            if cand.is_file():
                return cand
    return p


def load_body(name_or_path: str | Path) -> Body:
    """Parse a body file given by path or bundled name (BodyFileError with FILE:LINE:COLUMN)."""
    return parse_file(str(resolve_body(name_or_path)))


def resolve_genome(name_or_path: str | Path) -> Path:
    """A genome file's path as given if it exists, else the bundled ``<name>.genome.json``
    (so ``--genome walker`` works from any directory), else the path as given."""
    p = Path(name_or_path)
    if p.exists():
        return p
    if p.parent == Path("."):
        for cand in (BUNDLED / p.name, BUNDLED / f"{p.name}.genome.json"):
            if cand.is_file():
                return cand
    return p
