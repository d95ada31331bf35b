"""Where the repository's own files live (bodies/, static/) and how body names resolve."""

from __future__ import annotations

from pathlib import Path

from sim.body import Body
from sim.parser import load_body as _parse_file

REPO = Path(__file__).resolve().parents[2]
BODIES = REPO / "bodies"
STATIC = REPO / "static"
DEFAULT_BODY = BODIES / "humanoid.body"


def resolve_body(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else ``bodies/<name>.body`` (so ``--body quadruped``
    works), else the path as given (the parser then reports that it cannot be read)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    for cand in (BODIES / p, BODIES / f"{p}.body"):
        if cand.exists():
            return cand
    return p


def load_body(name_or_path: str | Path) -> Body:
    """Parse a body file given by path or bundled name (BodyFileError with FILE:LINE:COLUMN)."""
    return _parse_file(str(resolve_body(name_or_path)))
