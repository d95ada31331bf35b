"""Resizing one segment of a body file, in its text (docs/design.md §2).

A segment's size is three numbers of its ``segmentDimension`` (half-extents), but making a
leg longer in the text means changing more: ``segmentPosition`` goes from the segment's
centre of mass to the joint that hangs it on its parent, and each ``jointPosition`` under
its ``segmentChildren`` from its centre to a child's joint. :func:`resize_segment` changes
them together so the segment keeps hanging from the same joint, the same relative place on
it, and its children hang from the same relative places on it (each of those components
scaled by the segment's new half-extent over its old one); the base segment's
``segmentPosition`` is its initial place, not a joint, and stays.

A segment's mass (:func:`set_segment_mass`) is its ``segmentMass`` statement, in kg
(docs/design.md §2): the line is added after the segment's ``segmentPosition`` (with its
indentation, its line end, and its value column where spaces align it), or its number is
rewritten in place. Without it the mass follows the volume (§7.1.1: sqrt(x² + y² + z²) of
the half-extents, the head 3× dense, times the mass scale) and so changes with a resize; an
explicit mass stays as written.

The text stays the one truth: only the numbers that change are rewritten, in place (every
other character — comments, spacing, order — is kept), and the result is checked by the
parser.
"""

from __future__ import annotations

from dataclasses import dataclass

from .parser import parse_body
from .scanner import EOF, EOL, INT, REAL, WORD, Token, scan
from .settings import PhysicsSettings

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
    position_keyword: Token | None = None  # the segmentPosition keyword (where segmentMass goes)
    mass: Token | None = None  # the segmentMass number, if the segment has one
    joints: list[_Vector] | None = None  # jointPosition of each child, in file order


def _places(text: str) -> tuple[int | None, dict[int, _Place]]:
    """The base segment's id and, per segment id, the number tokens of its dimension,
    position, mass and children's joint positions (the text must parse)."""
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
            places[seg].position_keyword = line[0]
        elif seg is not None and word == "segmentMass":
            places[seg].mass = numbers[0]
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


def segment_mass(text: str, segment_id: int, settings: PhysicsSettings | None = None) -> float:
    """Segment ``segment_id``'s mass in kg as the world gets it: its ``segmentMass``, else
    §7.1.1's rule with ``settings``' mass scale and head density (KeyError if unknown)."""
    s = settings or PhysicsSettings()
    return parse_body(text, "body").segment_mass(segment_id, s.mass_scale, s.head_density)


def explicit_mass(text: str, segment_id: int) -> float | None:
    """Segment ``segment_id``'s ``segmentMass`` in kg, or None where the rule (§7.1.1) gives it."""
    return parse_body(text, "body").segment(segment_id).mass


def set_segment_mass(text: str, segment_id: int, mass: float, filename: str = "body.body") -> str:
    """``text`` with segment ``segment_id``'s ``segmentMass`` set to ``mass`` kg: its number
    rewritten in place, or the line added after the segment's ``segmentPosition`` (module
    docstring); ValueError for an unknown segment or a mass that is not > 0 as written."""
    parse_body(text, filename)
    places = _places(text)[1]
    if segment_id not in places:
        raise ValueError(f"no segment {segment_id} in the body (segments {', '.join(map(str, sorted(places)))})")
    written = number_text(float(mass))
    if not float(written) > 0:
        raise ValueError(f"a segment's mass must be > 0 kg (to 4 decimals), found {mass}")
    p = places[segment_id]
    lines = text.split("\n")
    if p.mass is not None:
        t = p.mass
        if float(t.text) == float(written):
            return text
        row = lines[t.line - 1]
        lines[t.line - 1] = row[:t.column - 1] + written + row[t.column - 1 + len(t.text):]
    else:
        key, first = p.position_keyword, p.position.tokens[0]
        row = lines[key.line - 1]
        indent = row[:key.column - 1]
        gap = row[key.column - 1 + len(key.text):first.column - 1]
        if len(gap) > 1 and gap.strip(" ") == "":  # the values aligned with spaces: the same column
            gap = " " * (len(key.text) + len(gap) - len("segmentMass"))
        end = "\r" if row.endswith("\r") else ""
        if key.line == len(lines) and not end and "\r\n" in text:  # the last line of a CRLF file
            lines[key.line - 1] = row + "\r"
        lines.insert(key.line, f"{indent}segmentMass{gap}{written}{end}")
    out = "\n".join(lines)
    parse_body(out, filename)
    return out
