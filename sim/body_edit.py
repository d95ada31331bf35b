"""Resizing one segment of a body file, in its text (docs/design.md §2).

A segment's size is three numbers of its ``segmentDimension`` (half-extents), but making a
leg longer in the text means changing more: ``segmentPosition`` goes from the segment's
centre of mass to the joint that hangs it on its parent, and each ``jointPosition`` under
its ``segmentChildren`` from its centre to a child's joint. :func:`resize_segment` changes
them together so the segment keeps hanging from the same joint, the same relative place on
it, and its children hang from the same relative places on it (each of those components
scaled by the segment's new half-extent over its old one); the base segment's
``segmentPosition`` is its initial place, not a joint, and stays.

The text stays the one truth: only the numbers that change are rewritten, in place (every
other character — comments, spacing, order — is kept), and the result is checked by the
parser. Mass follows the volume (§7.1.1: the file has densities, not masses).
"""

from __future__ import annotations

from dataclasses import dataclass

from .parser import parse_body
from .scanner import EOF, EOL, INT, REAL, WORD, Token, scan

AXES = ("x", "y", "z")  # the file's axes: x right, y up, z forward (docs/design.md §2)


@dataclass
class _Vector:
    tokens: list[Token]  # the three number tokens of a statement, in the text

    @property
    def values(self) -> list[float]:
        return [float(t.text) for t in self.tokens]


@dataclass
class _Place:
    dims: _Vector | None = None
    position: _Vector | None = None
    joints: list[_Vector] | None = None  # jointPosition of each child, in file order


def _places(text: str) -> tuple[int | None, dict[int, _Place]]:
    """The base segment's id and, per segment id, the number tokens of its dimension,
    position and children's joint positions (the text must parse)."""
    tokens = list(scan(text))
    lines: list[list[Token]] = []
    cur: list[Token] = []
    for t in tokens:
        if t.kind in (EOL, EOF):
            if cur:
                lines.append(cur)
            cur = []
        else:
            cur.append(t)
    base, places, seg = None, {}, None
    for line in lines:
        if line[0].kind != WORD:
            continue
        word, numbers = line[0].text, [t for t in line[1:] if t.kind in (INT, REAL)]
        if word == "basesegment":
            base = int(numbers[0].text)
        elif word == "segmentID":
            seg = int(numbers[0].text)
            places[seg] = _Place(joints=[])
        elif seg is not None and word == "segmentDimension":
            places[seg].dims = _Vector(numbers[:3])
        elif seg is not None and word == "segmentPosition":
            places[seg].position = _Vector(numbers[:3])
        elif seg is not None and word == "jointPosition":
            places[seg].joints.append(_Vector(numbers[:3]))
    return base, places


def segment_names(text: str) -> dict[int, str]:
    """Each segment id (file order) and the comment line just above its ``segment``
    statement ("head", "left upper arm"), or "" where there is none."""
    parse_body(text, "body")
    names: dict[int, str] = {}
    comment, pending = "", None
    for raw in text.split("\n"):
        line = raw.strip()
        if line.startswith("#"):
            comment = line.lstrip("#").strip()
        elif line == "segment":
            pending, comment = comment, ""
        elif line.startswith("segmentID") and pending is not None:
            names[int(line.split()[1])] = pending
            pending = None
        elif line:
            comment = ""
    return names


def number_text(v: float) -> str:
    """A REAL as a body file writes it: up to 4 decimals, at least one ("1.0", "0.36")."""
    s = f"{v:.4f}".rstrip("0")
    return s + "0" if s.endswith(".") else s


def segment_dims(text: str) -> dict[int, tuple[float, float, float]]:
    """Each segment's half-extents (x, y, z) as the text gives them."""
    parse_body(text, "body")
    return {sid: tuple(p.dims.values) for sid, p in _places(text)[1].items()}


def resize_segment(text: str, segment_id: int, dims, filename: str = "body.body") -> str:
    """``text`` with segment ``segment_id``'s half-extents set to ``dims`` (x, y, z, file
    units, each > 0) and its position and its children's joint positions scaled to match
    (module docstring); ValueError for an unknown segment or a size that is not positive."""
    parse_body(text, filename)  # a text that does not parse is reported as it is
    base, places = _places(text)
    if segment_id not in places:
        raise ValueError(f"no segment {segment_id} in the body (segments {', '.join(map(str, sorted(places)))})")
    dims = [float(v) for v in dims]
    if len(dims) != 3 or not all(v > 0 for v in dims):
        raise ValueError(f"a segment's half-extents must be three numbers > 0, found {dims}")
    p = places[segment_id]
    old = p.dims.values
    ratio = [new / was for new, was in zip(dims, old)]
    edits: dict[tuple[int, int], tuple[Token, float]] = {}
    for t, v in zip(p.dims.tokens, dims):
        edits[t.line, t.column] = (t, v)
    vectors = list(p.joints) + ([p.position] if segment_id != base and p.position is not None else [])
    for vec in vectors:
        for t, v, r in zip(vec.tokens, vec.values, ratio):
            if v != 0.0 and r != 1.0:
                edits[t.line, t.column] = (t, v * r)
    lines = text.split("\n")
    for (line, column), (t, v) in sorted(edits.items(), reverse=True):  # right to left: columns stay valid
        if float(t.text) == v:
            continue
        row = lines[line - 1]
        lines[line - 1] = row[:column - 1] + number_text(v) + row[column - 1 + len(t.text):]
    out = "\n".join(lines)
    parse_body(out, filename)
    return out
