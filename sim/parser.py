"""The body-file parser: tokens -> :class:`sim.body.Body` (thesis §5.2, App. B; docs/design.md §2).

A recursive-descent parser over :func:`sim.scanner.scan`, one small method per rule of
§5.2's EBNF (with App. B.3's ``;`` separators)::

    system   = initial body
    initial  = "basesegment" INT
    body     = segment {segment}
    segment  = "segment" id type dim pos [mass] [children]
    id       = "segmentID" INT            type = "segmentType" INT
    dim      = "segmentDimension" VECTOR  pos  = "segmentPosition" VECTOR
    mass     = "segmentMass" REAL
    children = "segmentChildren" child {child}
    child    = "child" cid jtype jpos jaxis jcon
    cid      = "childID" INT              jtype = "jointType" INT
    jpos     = "jointPosition" VECTOR
    jaxis    = "jointAxis" VECTOR [";" VECTOR]
    jcon     = "jointConstraint" NUM "," NUM [(";" | ",") NUM "," NUM]
    VECTOR   = REAL "," REAL "," REAL

Every keyword statement sits alone on its line (App. B.3: "my loader implicitly expects a
newline at the end of each statement"). Beyond the thesis: a REAL may be written as an
INT, constraint values (degrees) may be INT or REAL, §5.2's ``,`` is accepted between the
two constraint pairs as well as B.3's ``;``, and the optional ``segmentMass`` gives a
segment's mass in kg (> 0) in place of §7.1.1's rule for that segment (docs/design.md §2).

Every problem, syntactic or semantic, raises :class:`sim.errors.BodyFileError` with the
line and column of the offending token; missing things at the end of a line are reported
just past the line's last token, missing things at the end of the file at line
``n_lines + 1``, column 1 (see :mod:`sim.scanner`).

Sanity bounds beyond the thesis (so that no number can overflow downstream): an INT must
fit in 32 signed bits, a REAL must satisfy ``|x| <= 1e6``.

One module although long: the tokenizer and the errors are already their own
(:mod:`sim.scanner`, :mod:`sim.errors`); what is left is the grammar and the checks of what it
read, which share the parse records, the bounds and the token positions every message cites.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import PurePath

from .body import Body, Joint, JointType, Segment, SegmentType, Vec3
from .errors import BodyFileError
from .scanner import COMMA, EOF, EOL, INT, REAL, SEMICOLON, WORD, Token, scan

__all__ = ["parse_body", "load_body"]

INT_LIMIT = 2**31 - 1
REAL_LIMIT = 1e6
LIMIT_DEGREES = 180.0
SINGULAR_DEGREES = 90.0
PERPENDICULAR_TOLERANCE = 1e-6
MIN_AXIS_LENGTH = 1e-9

_SEGMENT_TYPES = "0 cuboid, 1 sphere or 2 capped cylinder"
_JOINT_TYPES = "0 ball-and-socket or 1 hinge"


def _show(token: Token) -> str:
    """How a found token appears in messages: quoted text, or 'end of line/file'."""
    if token.kind == EOL:
        return "end of line"
    if token.kind == EOF:
        return "end of file"
    text = token.text if len(token.text) <= 40 else token.text[:37] + "..."
    text = "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)
    return f"'{text}'"


# ---- intermediate records (tokens kept for positions) ---------------------------------
@dataclass
class _Number:
    value: float
    token: Token


@dataclass
class _Child:
    line: int
    cid: int
    cid_token: Token
    type: JointType
    position: Vec3
    axes: tuple[Vec3, ...]
    limits: tuple[tuple[float, float], ...]


@dataclass
class _Segment:
    line: int
    id: int
    id_token: Token
    type: SegmentType
    dims: Vec3
    position: Vec3
    mass: float | None = None
    children: list[_Child] = field(default_factory=list)


class _Parser:
    """Recursive descent over the token list; each method consumes one grammar rule."""

    def __init__(self, text: str, filename: str, name: str, max_segments: int):
        self.text = text
        self.tokens = list(scan(text))
        self.i = 0
        self.filename = filename
        self.name = name
        self.max_segments = max_segments
        self.segments: list[_Segment] = []
        self.ids: dict[int, _Segment] = {}

    # ---- token helpers -------------------------------------------------------------
    @property
    def tok(self) -> Token:
        return self.tokens[self.i]

    def advance(self) -> Token:
        token = self.tokens[self.i]
        if token.kind != EOF:
            self.i += 1
        return token

    def error(self, token: Token, message: str) -> BodyFileError:
        return BodyFileError(self.filename, token.line, token.column, message)

    def expected(self, what: str, token: Token | None = None) -> BodyFileError:
        token = token or self.tok
        return self.error(token, f"expected {what}, found {_show(token)}")

    def at_keyword(self, keyword: str) -> bool:
        return self.tok.kind == WORD and self.tok.text == keyword

    def keyword(self, keyword: str) -> Token:
        """A statement's keyword (case-sensitive, App. B)."""
        if not self.at_keyword(keyword):
            raise self.expected(f"'{keyword}'")
        return self.advance()

    def end_of_line(self, after: str) -> None:
        """Nothing may follow a statement on its line (App. B.3), not even a comment (B.2)."""
        if self.tok.kind != EOL:
            raise self.expected(f"end of line after {after}")
        self.advance()

    def separator(self, kind: str, after: str) -> Token:
        if self.tok.kind != kind:
            raise self.expected(f"'{kind}' after {after}")
        return self.advance()

    # ---- terminals (§5.2) ------------------------------------------------------------
    def integer(self, after: str) -> tuple[int, Token]:
        """INT = [+|-] digits."""
        token = self.tok
        if token.kind != INT:
            raise self.expected(f"INT after {after}")
        if len(token.text.lstrip("+-").lstrip("0")) > 10 or abs(int(token.text)) > INT_LIMIT:
            raise self.error(token, f"INT {_show(token)} is out of range (|value| <= {INT_LIMIT})")
        self.advance()
        return int(token.text), token

    def real(self, after: str, *, what: str = "REAL") -> _Number:
        """REAL = [+|-] digits '.' digits; an INT is accepted too."""
        token = self.tok
        if token.kind not in (INT, REAL):
            raise self.expected(f"{what} after {after}")
        value = float(token.text)
        if not abs(value) <= REAL_LIMIT:
            raise self.error(
                token, f"number {_show(token)} is out of range (|value| <= {REAL_LIMIT:.0f})"
            )
        self.advance()
        return _Number(value, token)

    def vector(self, context: str, after: str) -> list[_Number]:
        """VECTOR = REAL ',' REAL ',' REAL (commas glued to the numbers or spaced)."""
        x = self.real(after)
        self.separator(COMMA, f"REAL in {context}")
        y = self.real(f"',' in {context}")
        self.separator(COMMA, f"REAL in {context}")
        z = self.real(f"',' in {context}")
        return [x, y, z]

    # ---- rules -----------------------------------------------------------------------
    def system(self) -> Body:
        """system = initial body (§5.2)."""
        base, base_token = self.initial()
        self.body()
        return _Checker(self, base, base_token).build()

    def initial(self) -> tuple[int, Token]:
        """initial = "basesegment" INT."""
        self.keyword("basesegment")
        base = self.integer("'basesegment'")
        self.end_of_line("basesegment value")
        return base

    def body(self) -> None:
        """body = segment {segment}: one or more segments, then the end of the file."""
        if self.tok.kind == EOF:
            raise self.error(
                self.tok,
                "expected 'segment', found end of file (a body needs at least one segment)",
            )
        self.segment()
        while self.tok.kind != EOF:
            self.segment()

    def segment(self) -> None:
        """segment = "segment" id type dim pos [mass] [children]."""
        keyword = self.keyword("segment")
        if len(self.segments) >= self.max_segments:
            raise self.error(
                keyword, f"too many segments: at most {self.max_segments} are allowed"
            )
        self.end_of_line("'segment'")
        seg_id, id_token = self.segment_id()
        seg_type = self.segment_type()
        dims = self.segment_dimension(seg_type)
        position = self.segment_position()
        mass = self.segment_mass() if self.at_keyword("segmentMass") else None
        seg = _Segment(keyword.line, seg_id, id_token, seg_type, dims, position, mass)
        self.segments.append(seg)
        self.ids[seg_id] = seg
        if self.at_keyword("segmentChildren"):
            self.children(seg)
        elif self.tok.kind != EOF and not self.at_keyword("segment"):
            before = "'segmentChildren'" if mass is not None else "'segmentMass', 'segmentChildren'"
            raise self.expected(f"{before}, 'segment' or end of file")

    def segment_id(self) -> tuple[int, Token]:
        """id = "segmentID" INT; IDs are unique."""
        self.keyword("segmentID")
        seg_id, token = self.integer("'segmentID'")
        if seg_id in self.ids:
            first = self.ids[seg_id]
            raise self.error(
                token,
                f"duplicate segmentID {seg_id} (first defined by the segment on line {first.line})",
            )
        self.end_of_line("segmentID value")
        return seg_id, token

    def segment_type(self) -> SegmentType:
        """type = "segmentType" INT: 0 cuboid (thesis), 1 sphere, 2 capped cylinder."""
        self.keyword("segmentType")
        value, token = self.integer("'segmentType'")
        if value not in {t.value for t in SegmentType}:
            raise self.error(token, f"unknown segment type {value} (expected {_SEGMENT_TYPES})")
        self.end_of_line("segmentType value")
        return SegmentType(value)

    def segment_dimension(self, seg_type: SegmentType) -> Vec3:
        """dim = "segmentDimension" VECTOR: positive half-extents, shaped by the type."""
        self.keyword("segmentDimension")
        dims = self.vector("segmentDimension", "'segmentDimension'")
        for d in dims:
            if d.value <= 0:
                raise self.error(
                    d.token, f"segmentDimension values must be positive, found {_show(d.token)}"
                )
        values = tuple(d.value for d in dims)
        shown = ", ".join(d.token.text for d in dims)
        if seg_type == SegmentType.SPHERE:
            for d in dims[1:]:
                if d.value != dims[0].value:
                    raise self.error(
                        d.token,
                        f"a sphere's three dimensions must be equal (the radius), found {shown}",
                    )
        elif seg_type == SegmentType.CAPSULE:
            axis = values.index(max(values))
            a, b = (dims[k] for k in range(3) if k != axis)
            if a.value != b.value:
                raise self.error(
                    b.token,
                    "a capped cylinder needs two equal dimensions (the radius) and a third at"
                    f" least as long (its axis), found {shown}",
                )
        self.end_of_line("segmentDimension vector")
        return values  # type: ignore[return-value]

    def segment_position(self) -> Vec3:
        """pos = "segmentPosition" VECTOR."""
        self.keyword("segmentPosition")
        position = self.vector("segmentPosition", "'segmentPosition'")
        self.end_of_line("segmentPosition vector")
        return tuple(p.value for p in position)  # type: ignore[return-value]

    def segment_mass(self) -> float:
        """mass = "segmentMass" REAL: the segment's mass in kg, > 0 (beyond the thesis: it
        replaces §7.1.1's sqrt(x² + y² + z²) rule for this segment; docs/design.md §2)."""
        self.keyword("segmentMass")
        mass = self.real("'segmentMass'")
        if mass.value <= 0:
            raise self.error(
                mass.token, f"segmentMass must be positive (kilograms), found {_show(mass.token)}"
            )
        self.end_of_line("segmentMass value")
        return mass.value

    def children(self, seg: _Segment) -> None:
        """children = "segmentChildren" child {child}."""
        self.keyword("segmentChildren")
        self.end_of_line("'segmentChildren'")
        seg.children.append(self.child())
        while self.at_keyword("child"):
            seg.children.append(self.child())
        if self.at_keyword("segmentMass"):
            raise self.error(
                self.tok, "segmentMass belongs after segmentPosition, before segmentChildren"
            )
        if self.tok.kind != EOF and not self.at_keyword("segment"):
            raise self.expected("'child', 'segment' or end of file")

    def child(self) -> _Child:
        """child = "child" cid jtype jpos jaxis jcon."""
        keyword = self.keyword("child")
        self.end_of_line("'child'")
        cid, cid_token = self.child_id()
        joint_type = self.joint_type()
        position = self.joint_position()
        axes = self.joint_axis(joint_type)
        limits = self.joint_constraint(joint_type)
        return _Child(keyword.line, cid, cid_token, joint_type, position, axes, limits)

    def child_id(self) -> tuple[int, Token]:
        """cid = "childID" INT (checked against the segment IDs once all are read)."""
        self.keyword("childID")
        value = self.integer("'childID'")
        self.end_of_line("childID value")
        return value

    def joint_type(self) -> JointType:
        """jtype = "jointType" INT: 0 ball-and-socket, 1 hinge (App. B.2)."""
        self.keyword("jointType")
        value, token = self.integer("'jointType'")
        if value not in {t.value for t in JointType}:
            raise self.error(token, f"unknown joint type {value} (expected {_JOINT_TYPES})")
        self.end_of_line("jointType value")
        return JointType(value)

    def joint_position(self) -> Vec3:
        """jpos = "jointPosition" VECTOR."""
        self.keyword("jointPosition")
        position = self.vector("jointPosition", "'jointPosition'")
        self.end_of_line("jointPosition vector")
        return tuple(p.value for p in position)  # type: ignore[return-value]

    def joint_axis(self, joint_type: JointType) -> tuple[Vec3, ...]:
        """jaxis = "jointAxis" VECTOR [";" VECTOR]: a ball joint has 2 perpendicular axes
        (first, principal), a hinge 1 (App. B.2)."""
        self.keyword("jointAxis")
        first = self.axis_vector("jointAxis", "'jointAxis'")
        if joint_type == JointType.HINGE:
            if self.tok.kind == SEMICOLON:
                raise self.error(
                    self.tok,
                    "a hinge joint takes exactly 1 jointAxis vector, found a second after ';'",
                )
            self.end_of_line("jointAxis vector")
            return (tuple(n.value for n in first),)  # type: ignore[return-value]
        if self.tok.kind == EOL:
            raise self.error(
                self.tok,
                "a ball-and-socket joint needs 2 jointAxis vectors: expected ';' and a second"
                " vector, found end of line",
            )
        self.separator(SEMICOLON, "the first jointAxis vector")
        second = self.axis_vector("jointAxis", "';' in jointAxis")
        u = [n.value for n in first]
        v = [n.value for n in second]
        cos = sum(a * b for a, b in zip(u, v)) / (math.hypot(*u) * math.hypot(*v))
        if abs(cos) > PERPENDICULAR_TOLERANCE:
            angle = math.degrees(math.acos(max(-1.0, min(1.0, cos))))
            raise self.error(
                second[0].token,
                "a ball-and-socket joint's two jointAxis vectors must be perpendicular,"
                f" found an angle of {angle:.4g} degrees",
            )
        self.end_of_line("the second jointAxis vector")
        return (tuple(u), tuple(v))  # type: ignore[return-value]

    def axis_vector(self, context: str, after: str) -> list[_Number]:
        """One axis: a VECTOR of non-zero length."""
        vec = self.vector(context, after)
        if math.hypot(*(n.value for n in vec)) < MIN_AXIS_LENGTH:
            raise self.error(vec[0].token, "a jointAxis vector must not have zero length")
        return vec

    def joint_constraint(self, joint_type: JointType) -> tuple[tuple[float, float], ...]:
        """jcon = "jointConstraint" NUM "," NUM [(";"|",") NUM "," NUM]: limits in degrees,
        one pair for a hinge, two for a ball joint (first/implicit, principal; App. B.2)."""
        self.keyword("jointConstraint")
        first = self.limit_pair("'jointConstraint'")
        if joint_type == JointType.HINGE:
            if self.tok.kind in (SEMICOLON, COMMA):
                raise self.error(
                    self.tok,
                    "a hinge joint takes exactly 1 jointConstraint pair, found a second after"
                    f" {_show(self.tok)}",
                )
            self.end_of_line("the jointConstraint pair")
            return ((first[0].value, first[1].value),)
        if self.tok.kind == EOL:
            raise self.error(
                self.tok,
                "a ball-and-socket joint needs 2 jointConstraint pairs: expected ';' and a"
                " second pair, found end of line",
            )
        if self.tok.kind not in (SEMICOLON, COMMA):
            raise self.expected("';' or ',' after the first jointConstraint pair")
        sep = self.advance()
        second = self.limit_pair(f"{_show(sep)} in jointConstraint")
        if max(abs(first[0].value), abs(first[1].value)) >= SINGULAR_DEGREES:
            for n in second:
                if abs(n.value) >= SINGULAR_DEGREES:
                    raise self.error(
                        n.token,
                        f"the first jointConstraint pair ({first[0].token.text},"
                        f" {first[1].token.text}) reaches ±90 degrees, so the second pair must"
                        " stay strictly inside ±90 (at most one range of a ball joint may reach"
                        f" ±90), found {_show(n.token)}",
                    )
        self.end_of_line("the second jointConstraint pair")
        return ((first[0].value, first[1].value), (second[0].value, second[1].value))

    def limit_pair(self, after: str) -> tuple[_Number, _Number]:
        """NUM ',' NUM: a lower and an upper limit within [-180, 180] degrees."""
        lo = self.real(after, what="INT or REAL")
        self.separator(COMMA, "the lower limit in jointConstraint")
        hi = self.real("',' in jointConstraint", what="INT or REAL")
        for n in (lo, hi):
            if abs(n.value) > LIMIT_DEGREES:
                raise self.error(
                    n.token,
                    f"jointConstraint value {_show(n.token)} is outside [-180, 180] degrees",
                )
        if lo.value > hi.value:
            raise self.error(
                lo.token,
                f"jointConstraint lower limit {_show(lo.token)} is greater than the upper"
                f" limit {_show(hi.token)}",
            )
        return lo, hi


class _Checker:
    """The whole-file checks (§5.2: one articulated system, a tree from the base segment)
    and the construction of the :class:`Body`."""

    def __init__(self, parser: _Parser, base: int, base_token: Token):
        self.p = parser
        self.base = base
        self.base_token = base_token
        self.parent: dict[int, tuple[_Segment, _Child]] = {}

    def build(self) -> Body:
        p = self.p
        if self.base not in p.ids:
            raise p.error(
                self.base_token, f"basesegment {self.base} is not a segmentID of this file"
            )
        self.link()
        self.check_cycles()
        self.check_connected()
        if not self.parent:
            raise p.error(
                self.base_token,
                f"a body needs at least one joint: the base segment {self.base} has no children,"
                " so there is nothing to control",
            )
        return self.body()

    def link(self) -> None:
        """Every childID names a segment that is not the base and has no other parent."""
        p = self.p
        for seg in p.segments:
            for child in seg.children:
                token = child.cid_token
                if child.cid not in p.ids:
                    raise p.error(token, f"childID {child.cid} is not a segmentID of this file")
                if child.cid == self.base:
                    raise p.error(
                        token,
                        f"the base segment {self.base} cannot be a child"
                        f" (listed by segment {seg.id})",
                    )
                if child.cid in self.parent:
                    first, first_child = self.parent[child.cid]
                    raise p.error(
                        token,
                        f"segment {child.cid} has two parents: it is already a child of segment"
                        f" {first.id} (line {first_child.line})",
                    )
                self.parent[child.cid] = (seg, child)

    def check_cycles(self) -> None:
        """Following parents from any segment must end at a segment without a parent."""
        state: dict[int, int] = {}  # 1 = on the current path, 2 = done
        for seg in self.p.segments:
            path: list[int] = []
            node = seg.id
            while node in self.parent and state.get(node) is None:
                state[node] = 1
                path.append(node)
                node = self.parent[node][0].id
            if state.get(node) == 1:  # came back to the current path: a cycle
                cycle = path[path.index(node):]
                self.report_cycle(cycle)
            for n in path:
                state[n] = 2

    def report_cycle(self, cycle: list[int]) -> None:
        # cycle lists child -> parent; the closing edge is the one written last in the file
        edges = [self.parent[c][1] for c in cycle]
        closing = max(edges, key=lambda e: (e.cid_token.line, e.cid_token.column))
        start = closing.cid
        order = [start]  # parent -> child order, starting at the closing edge's child
        children = {self.parent[c][0].id: c for c in cycle}
        node = children[start]
        while node != start:
            order.append(node)
            node = children[node]
        order.append(start)
        chain = " -> ".join(str(n) for n in order)
        raise self.p.error(
            closing.cid_token, f"cycle of segments: {chain} (each lists the next as a child)"
        )

    def check_connected(self) -> None:
        """§5.2: each segment is joined to the one articulated system of the base."""
        for seg in self.p.segments:
            if seg.id != self.base and seg.id not in self.parent:
                raise self.p.error(
                    seg.id_token,
                    f"segment {seg.id} is not connected to the base segment {self.base}:"
                    " no segment lists it as a child",
                )

    def body(self) -> Body:
        """Joints in tree order: breadth-first from the base, children in file order."""
        p = self.p
        joints: list[Joint] = []
        queue = [self.base]
        for seg_id in queue:  # grows while iterating
            for c in p.ids[seg_id].children:
                joints.append(Joint(seg_id, c.cid, c.type, c.position, c.axes, c.limits, c.line))
                queue.append(c.cid)
        segments = tuple(
            Segment(s.id, s.type, s.dims, s.position, s.line, s.mass) for s in p.segments
        )
        return Body(p.name, self.base, segments, tuple(joints), source=p.text)


MAX_SEGMENTS = 64
"""The most segments a body file may have (every door: CLI, API, GUI)."""
MAX_BODY_BYTES = 64 * 1024
"""The largest body file, in UTF-8 bytes (every door: CLI, API, GUI)."""


def _check_size(data: bytes, filename: str, max_bytes: int, total: int | None = None) -> None:
    """Refuse more than ``max_bytes``, at the line and column where the limit is crossed."""
    if len(data) > max_bytes:
        before = data[:max_bytes]
        line = before.count(b"\n") + 1
        column = len(before[before.rfind(b"\n") + 1 :].decode("utf-8", errors="replace")) + 1
        size = f"{total} bytes" if total and total > max_bytes else f"more than {max_bytes} bytes"
        raise BodyFileError(
            filename, line, column, f"body file too large: {size} (at most {max_bytes})"
        )


def parse_body(
    text: str,
    filename: str = "<body>",
    *,
    name: str | None = None,
    max_segments: int = MAX_SEGMENTS,
    max_bytes: int = MAX_BODY_BYTES,
) -> Body:
    """Parse a body file's text (thesis §5.2, App. B) into a :class:`Body`.

    ``name`` defaults to the stem of ``filename``; errors raise :class:`BodyFileError`
    reported as ``filename:LINE:COLUMN: message``. A text over ``max_bytes`` (UTF-8) is
    refused where the limit is crossed, before any parsing.
    """
    if name is None:
        name = PurePath(filename).stem
    _check_size(text.encode("utf-8", errors="surrogatepass"), filename, max_bytes)
    return _Parser(text, filename, name, max_segments).system()


def load_body(
    path: str | os.PathLike, *, max_segments: int = MAX_SEGMENTS, max_bytes: int = MAX_BODY_BYTES
) -> Body:
    """Read and parse a UTF-8 body file (a leading byte-order mark is ignored)."""
    filename = str(path)
    try:
        with open(path, "rb") as f:
            data = f.read(max_bytes + 4)  # never more than the limit (and a BOM) from a huge file
            total = os.fstat(f.fileno()).st_size
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise BodyFileError(filename, 1, 1, f"cannot read the body file: {reason}") from None
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    _check_size(data, filename, max_bytes, total)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start]
        line = before.count(b"\n") + 1
        line_start = before.rfind(b"\n") + 1
        column = len(before[line_start:].decode("utf-8", errors="replace")) + 1
        message = f"the body file is not valid UTF-8: cannot decode byte 0x{data[exc.start]:02x}"
        raise BodyFileError(filename, line, column, message) from None
    return parse_body(text, filename, max_segments=max_segments, max_bytes=max_bytes)
