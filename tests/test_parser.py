"""The body-file scanner and parser (thesis §5.2, App. B; docs/design.md §2)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.body import JointType, SegmentType
from sim.errors import BodyFileError
from sim.parser import load_body, parse_body
from sim.scanner import scan

HUMANOID_PATH = Path(__file__).resolve().parent.parent / "bodies" / "humanoid.body"
HUMANOID = HUMANOID_PATH.read_text(encoding="utf-8")

# A tiny 3-segment body: 0 -(ball)- 1 -(hinge)- 2. Line numbers are used below.
TINY = """\
basesegment 0
segment
segmentID 0
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 0.0, 0.0
segmentChildren
  child
    childID 1
    jointType 0
    jointPosition 0.0, 1.0, 0.0
    jointAxis 1.0, 0.0, 0.0; 0.0, 1.0, 0.0
    jointConstraint -45, 45; -30, 30
segment
segmentID 1
segmentType 0
segmentDimension 0.5, 0.5, 0.5
segmentPosition 0.0, -0.5, 0.0
segmentChildren
  child
    childID 2
    jointType 1
    jointPosition 0.0, 0.5, 0.0
    jointAxis 1.0, 0.0, 0.0
    jointConstraint 0, 90
segment
segmentID 2
segmentType 0
segmentDimension 0.5, 0.5, 0.5
segmentPosition 0.0, -0.5, 0.0
"""

# Segments 1 and 2 list each other; the base 0 has no children.
CYCLE = """\
basesegment 0
segment
segmentID 0
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 0.0, 0.0
segment
segmentID 1
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 0.0, 0.0
segmentChildren
  child
    childID 2
    jointType 1
    jointPosition 0.0, 1.0, 0.0
    jointAxis 1.0, 0.0, 0.0
    jointConstraint 0, 90
segment
segmentID 2
segmentType 0
segmentDimension 1.0, 1.0, 1.0
segmentPosition 0.0, 0.0, 0.0
segmentChildren
  child
    childID 1
    jointType 1
    jointPosition 0.0, 1.0, 0.0
    jointAxis 1.0, 0.0, 0.0
    jointConstraint 0, 90
"""

# A valid file with a sphere and a capsule, glued and spaced separators, ',' and ';'
# between constraint pairs, integers for REALs, tabs, CRLF line ends and comments.
SHAPES = (
    "# shapes\r\n"
    "  # indented comment\r\n"
    "basesegment\t+1\r\n"
    "\r\n"
    "segment\r\n"
    "segmentID 1\r\n"
    "segmentType 2\r\n"
    "segmentDimension 0.5,2.0,0.5\r\n"
    "segmentPosition 0 , 3 , 0\r\n"
    "segmentChildren\r\n"
    "child\r\n"
    "childID 7\r\n"
    "jointType 0\r\n"
    "jointPosition 0.0, 2.5, 0.0\r\n"
    "jointAxis 1.0,0.0,0.0;0.0,1.0,0.0\r\n"
    "jointConstraint -100.5, 100, -45.0, 45\r\n"
    "child\r\n"
    "childID -3\r\n"
    "jointType 1\r\n"
    "jointPosition 0.0, -2.5, 0.0\r\n"
    "jointAxis 1 , 0 , 0\r\n"
    "jointConstraint -10,10\r\n"
    "segment\r\n"
    "segmentID 7\r\n"
    "segmentType 1\r\n"
    "segmentDimension 0.75, 0.75, 0.75\r\n"
    "segmentPosition 0.0, -0.75, 0.0\r\n"
    "segment\r\n"
    "segmentID -3\r\n"
    "segmentType 0\r\n"
    "segmentDimension 1.0, 0.25, 1.0\r\n"
    "segmentPosition 0.0, 0.25, 0.0"  # no final newline
)


# ---- text editing helpers ----------------------------------------------------------------
def edit(text: str, line: int, old: str, new: str) -> str:
    """Replace ``old`` by ``new`` on 1-based ``line`` (which must contain ``old``)."""
    lines = text.split("\n")
    assert old in lines[line - 1], (line, lines[line - 1])
    lines[line - 1] = lines[line - 1].replace(old, new, 1)
    return "\n".join(lines)


def delete(text: str, first: int, last: int | None = None) -> str:
    """Delete 1-based lines ``first..last``."""
    lines = text.split("\n")
    del lines[first - 1 : (last or first)]
    return "\n".join(lines)


def head(text: str, n: int) -> str:
    """The first ``n`` lines, newline-terminated."""
    return "\n".join(text.split("\n")[:n]) + "\n"


def with_mass(text: str, line: int, statement: str) -> str:
    """``statement`` (a ``segmentMass`` line, or anything) inserted after 1-based ``line``."""
    lines = text.split("\n")
    lines.insert(line, statement)
    return "\n".join(lines)


# ---- the humanoid ------------------------------------------------------------------------
def test_humanoid():
    body = load_body(HUMANOID_PATH)
    assert body.name == "humanoid"
    assert body.source == HUMANOID
    assert len(body.segments) == 18
    assert len(body.joints) == 17
    assert (body.n_ball, body.n_hinge, body.dof) == (13, 4, 43)
    assert body.base == 4
    assert body.reference == 0
    assert body.standing_height == pytest.approx(22.6)
    assert [s.id for s in body.segments] == list(range(18))
    first = body.joints[0]
    assert (first.parent, first.child, first.type) == (4, 3, JointType.BALL)
    assert first.position == (0.0, 0.7, -0.1)
    assert first.axes == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert first.limits == ((-25.0, 25.0), (-15.0, 15.0))
    assert first.line == 113
    # breadth-first from the base, children in file order
    assert body.order == (4, 3, 5, 2, 6, 9, 1, 12, 15, 7, 10, 0, 13, 16, 8, 11, 14, 17)
    head_seg = body.segment(0)
    assert head_seg.type == SegmentType.CUBOID
    assert head_seg.half_extents == (1.0, 1.0, 1.0)
    assert head_seg.position == (0.0, -1.1, -0.5)
    assert head_seg.line == 46
    knee = body.parent_joint[7]
    assert knee.type == JointType.HINGE
    assert knee.axes == ((-1.0, 0.0, 0.0),)
    assert knee.limits == ((0.0, 90.0),)
    assert body.parent_joint[12].limits == ((-100.0, 100.0), (-40.0, 40.0))
    assert body.parent_joint[15].axes == ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0))


def test_humanoid_crlf_and_name():
    crlf = HUMANOID.replace("\n", "\r\n")
    body = parse_body(crlf, "x/y/walker.body")
    assert body.name == "walker"
    assert body == parse_body(HUMANOID, "humanoid.body", name="walker")
    assert body.source == crlf
    assert parse_body(HUMANOID, name="hal").name == "hal"
    assert parse_body(HUMANOID).name == "<body>"


def test_tiny():
    body = parse_body(TINY)
    assert body.order == (0, 1, 2)
    assert [j.type for j in body.joints] == [JointType.BALL, JointType.HINGE]
    assert body.dof == 4


def test_shapes_and_separators():
    body = parse_body(SHAPES, "shapes.body")
    assert body.base == 1
    assert [(s.id, s.type) for s in body.segments] == [
        (1, SegmentType.CAPSULE),
        (7, SegmentType.SPHERE),
        (-3, SegmentType.CUBOID),
    ]
    assert [s.line for s in body.segments] == [5, 23, 28]
    assert body.segment(1).half_extents == (0.5, 2.0, 0.5)
    assert body.segment(1).position == (0.0, 3.0, 0.0)
    ball, hinge = body.joints
    assert (ball.parent, ball.child, ball.line) == (1, 7, 11)
    assert ball.limits == ((-100.5, 100.0), (-45.0, 45.0))
    assert ball.axes == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    assert (hinge.child, hinge.axes, hinge.limits) == (-3, ((1.0, 0.0, 0.0),), ((-10.0, 10.0),))
    # ',' and ';' between the constraint pairs are the same
    assert parse_body(SHAPES.replace("100, -45.0", "100; -45.0"), "shapes") == body


def test_segment_mass_is_optional_and_in_kilograms():
    """``segmentMass`` after ``segmentPosition`` (docs/design.md §2): that segment's mass in
    kg, an INT accepted; the others and every file without it keep §7.1.1's rule (None)."""
    text = with_mass(with_mass(TINY, 18, "segmentMass   4"), 6, "  segmentMass 12.5")
    body = parse_body(text, "tiny")
    assert [s.mass for s in body.segments] == [12.5, 4.0, None]
    assert body.segment_mass(0, 1.8, 3.0) == 12.5 and body.segment_mass(1, 1.8, 3.0) == 4.0
    rule = parse_body(TINY, "tiny")
    assert body.segment_mass(2, 1.8, 3.0) == rule.segment_mass(2, 1.8, 3.0)
    assert body.mass(1.8, 3.0) == pytest.approx(rule.mass(1.8, 3.0) - rule.segment_mass(0, 1.8, 3.0)
                                                - rule.segment_mass(1, 1.8, 3.0) + 16.5)
    assert [replace(j, line=0) for j in body.joints] == [replace(j, line=0) for j in rule.joints]
    assert all(s.mass is None for s in rule.segments + load_body(HUMANOID_PATH).segments)


def test_axes_kept_as_written_and_oblique_perpendicular():
    text = edit(TINY, 12, "1.0, 0.0, 0.0; 0.0, 1.0, 0.0", "2.0, 2.0, 0.0; -3.0, 3.0, 0.0")
    joint = parse_body(text).joints[0]
    assert joint.axes == ((2.0, 2.0, 0.0), (-3.0, 3.0, 0.0))


def test_capsule_and_sphere_shapes_ok():
    sphere = edit(edit(TINY, 16, "0", "1"), 17, "0.5, 0.5, 0.5", "0.25, 0.25, 0.25")
    assert parse_body(sphere).segment(1).type == SegmentType.SPHERE
    capsule = edit(edit(TINY, 28, "0", "2"), 29, "0.5, 0.5, 0.5", "0.2, 0.2, 0.9")
    assert parse_body(capsule).segment(2).half_extents == (0.2, 0.2, 0.9)
    round_capsule = edit(TINY, 28, "0", "2")  # all equal: a capsule as long as wide
    assert parse_body(round_capsule).segment(2).type == SegmentType.CAPSULE


def test_scanner_tokens():
    tokens = list(scan("  # comment\nsegmentDimension 1.0,-2 ,+3.5 # x\r\n\n"))
    assert [(t.kind, t.text, t.line, t.column) for t in tokens] == [
        ("WORD", "segmentDimension", 2, 1),
        ("REAL", "1.0", 2, 18),
        (",", ",", 2, 21),
        ("INT", "-2", 2, 22),
        (",", ",", 2, 25),
        ("REAL", "+3.5", 2, 26),
        ("#", "#", 2, 31),
        ("WORD", "x", 2, 33),
        ("EOL", "", 2, 34),
        ("EOF", "", 4, 1),
    ]
    assert [t.kind for t in scan("")] == ["EOF"]
    assert list(scan("a"))[-1].line == 2


# ---- malformed files ----------------------------------------------------------------------
def bad(text, line, column, fragments, kwargs=None, *, id):
    """One malformed file: the exact position and fragments of the message expected."""
    return pytest.param(text, line, column, fragments, kwargs or {}, id=id)


MALFORMED = [
    # -- the overall structure
    bad("", 1, 1, ["expected 'basesegment', found end of file"], id="empty"),
    bad("# only\n\n  # comments\n", 4, 1,
        ["expected 'basesegment', found end of file"], id="only-comments"),
    bad(delete(TINY, 1), 1, 1, ["expected 'basesegment', found 'segment'"],
        id="no-basesegment"),
    bad("basesegment 0\n", 2, 1, ["expected 'segment', found end of file"],
        id="no-segments"),
    bad(edit(TINY, 2, "segment", "segmnt"), 2, 1,
        ["expected 'segment', found 'segmnt'"], id="misspelt-segment"),
    bad(edit(TINY, 3, "segmentID", "segmentid"), 3, 1,
        ["expected 'segmentID', found 'segmentid'"], id="keyword-case"),
    bad(delete(TINY, 4), 4, 1,
        ["expected 'segmentType', found 'segmentDimension'"], id="missing-statement"),
    bad(delete(HUMANOID, 176), 176, 1,
        ["expected 'segmentID', found 'segmentType'"], id="humanoid-line-deleted"),
    bad(head(TINY, 28), 29, 1, ["expected 'segmentDimension', found end of file"],
        id="eof-mid-segment"),
    bad(head(TINY, 22), 23, 1, ["expected 'jointPosition', found end of file"],
        id="eof-mid-child"),
    bad(TINY + "segmentChildren\n", 32, 1, ["expected 'child', found end of file"],
        id="eof-after-segmentChildren"),
    bad(delete(TINY, 20, 25), 20, 1, ["expected 'child', found 'segment'"],
        id="segmentChildren-without-child"),
    bad(edit(TINY, 14, "segment", "  foo\nsegment"), 14, 3,
        ["expected 'child', 'segment' or end of file, found 'foo'"], id="junk-line"),
    bad(TINY + "childID 3\n", 31, 1,
        ["expected 'segmentMass', 'segmentChildren', 'segment' or end of file, found 'childID'"],
        id="child-statement-without-child"),
    # -- one statement per line, comments (App. B.2)
    bad(edit(TINY, 2, "segment", "segment 0"), 2, 9,
        ["expected end of line after 'segment', found '0'"], id="segment-with-argument"),
    bad(edit(TINY, 3, "0", "0 1"), 3, 13,
        ["expected end of line after segmentID value, found '1'"], id="extra-token"),
    bad(edit(HUMANOID, 43, "4", "4  # waist"), 43, 21,
        ["expected end of line after basesegment value, found '#'"],
        id="comment-after-statement"),
    bad(edit(TINY, 13, "-30, 30", "-30, 30# pairs"), 13, 37,
        ["expected end of line after the second jointConstraint pair, found '#'"],
        id="glued-comment"),
    # -- missing things at the end of a line
    bad(edit(TINY, 1, " 0", ""), 1, 12,
        ["expected INT after 'basesegment', found end of line"], id="basesegment-no-value"),
    bad(edit(TINY, 3, " 0", "   "), 3, 10,
        ["expected INT after 'segmentID', found end of line"],
        id="segmentID-no-value-trailing-blanks"),
    bad(edit(TINY, 6, "0.0, 0.0, 0.0", "0.0, 0.0,"), 6, 26,
        ["expected REAL after ',' in segmentPosition, found end of line"],
        id="vector-ends-after-comma"),
    bad(edit(TINY, 6, "0.0, 0.0, 0.0", "0.0, 0.0"), 6, 25,
        ["expected ',' after REAL in segmentPosition, found end of line"],
        id="vector-two-components"),
    bad(edit(TINY, 13, "-30, 30", "-30,"), 13, 34,
        ["expected INT or REAL after ',' in jointConstraint, found end of line"],
        id="constraint-ends-after-comma"),
    # -- numbers: INT and REAL (§5.2)
    bad(edit(TINY, 1, "0", "4.0"), 1, 13,
        ["expected INT after 'basesegment', found '4.0'"], id="real-for-int"),
    bad(edit(TINY, 3, "0", "one"), 3, 11,
        ["expected INT after 'segmentID', found 'one'"], id="word-for-int"),
    bad(edit(TINY, 10, "0", "0.0"), 10, 15,
        ["expected INT after 'jointType', found '0.0'"], id="real-jointType"),
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", "1.0, x, 1.0"), 5, 23,
        ["expected REAL after ',' in segmentDimension, found 'x'"], id="word-for-real"),
    bad(edit(HUMANOID, 49, "1.0, 1.0, 1.0", "1.0, x, 1.0"), 49, 23,
        ["expected REAL after ',' in segmentDimension, found 'x'"],
        id="humanoid-word-for-real"),
    bad(edit(TINY, 6, "0.0, 0.0, 0.0", "0.0, 1e3, 0.0"), 6, 22,
        ["expected REAL after ',' in segmentPosition, found '1e3'"], id="exponent"),
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", ".5, 1.0, 1.0"), 5, 18,
        ["expected REAL after 'segmentDimension', found '.5'"], id="no-leading-digit"),
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", "1.0, 1.0, 1."), 5, 28,
        ["expected REAL after ',' in segmentDimension, found '1.'"], id="no-fraction"),
    bad(edit(TINY, 11, "0.0, 1.0, 0.0", "0.0, 1.0.0, 0.0"), 11, 24,
        ["expected REAL after ',' in jointPosition, found '1.0.0'"], id="two-points"),
    bad(edit(TINY, 12, "1.0, 0.0, 0.0;", "nan, 0.0, 0.0;"), 12, 15,
        ["expected REAL after 'jointAxis', found 'nan'"], id="nan"),
    bad(edit(TINY, 13, "-45", "inf"), 13, 21,
        ["expected INT or REAL after 'jointConstraint', found 'inf'"], id="inf"),
    bad(edit(TINY, 3, "0", "99999999999"), 3, 11,
        ["INT '99999999999' is out of range"], id="int-out-of-range"),
    bad(edit(TINY, 6, "0.0, 0.0, 0.0", "0.0, 0.0, 10000000.0"), 6, 27,
        ["number '10000000.0' is out of range"], id="real-out-of-range"),
    # -- separators, glued and spaced
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", "1.0 1.0, 1.0"), 5, 22,
        ["expected ',' after REAL in segmentDimension, found '1.0'"], id="missing-comma"),
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", "1.0,1.0,,1.0"), 5, 26,
        ["expected REAL after ',' in segmentDimension, found ','"], id="glued-double-comma"),
    bad(edit(TINY, 5, "1.0, 1.0, 1.0", "1.0 , 1.0 ; 1.0"), 5, 28,
        ["expected ',' after REAL in segmentDimension, found ';'"],
        id="spaced-semicolon-in-vector"),
    bad(edit(TINY, 12, "0.0; 0.0", "0.0, 0.0"), 12, 28,
        ["expected ';' after the first jointAxis vector, found ','"], id="axis-comma"),
    bad(edit(TINY, 13, "-45, 45", "-45 45"), 13, 25,
        ["expected ',' after the lower limit in jointConstraint, found '45'"],
        id="constraint-missing-comma"),
    bad(edit(TINY, 13, "-30, 30", "-30, 30; 1, 2"), 13, 37,
        ["expected end of line after the second jointConstraint pair, found ';'"],
        id="three-constraint-pairs"),
    # -- whitespace and line ends
    bad(edit(TINY, 3, " 0", "\t\tx"), 3, 12,
        ["expected INT after 'segmentID', found 'x'"], id="tabs"),
    bad(edit(TINY, 3, " 0", "").replace("\n", "\r\n"), 3, 10,
        ["expected INT after 'segmentID', found end of line"], id="crlf"),
    bad(edit(TINY, 3, "segmentID", "segmentID\x00"), 3, 1,
        ["expected 'segmentID', found 'segmentID\\x00'"], id="control-character"),
    # -- semantic: types and shapes
    bad(edit(TINY, 4, "0", "3"), 4, 13, ["unknown segment type 3"], id="segment-type"),
    bad(edit(TINY, 10, "0", "2"), 10, 15, ["unknown joint type 2"], id="joint-type"),
    bad(edit(TINY, 17, "0.5, 0.5, 0.5", "0.5, 0.0, 0.5"), 17, 23,
        ["segmentDimension values must be positive, found '0.0'"], id="zero-dimension"),
    bad(edit(TINY, 29, "0.5, 0.5, 0.5", "0.5, 0.5, -0.5"), 29, 28,
        ["segmentDimension values must be positive, found '-0.5'"],
        id="negative-dimension"),
    bad(edit(edit(TINY, 16, "0", "1"), 17, "0.5, 0.5, 0.5", "0.5, 0.6, 0.5"), 17, 23,
        ["a sphere's three dimensions must be equal"], id="sphere-unequal"),
    bad(edit(edit(TINY, 16, "0", "2"), 17, "0.5, 0.5, 0.5", "1.0, 1.0, 0.5"), 17, 28,
        ["a capped cylinder needs two equal dimensions"], id="capsule-too-short"),
    # -- semantic: IDs and the tree
    bad(edit(TINY, 27, "2", "1"), 27, 11,
        ["duplicate segmentID 1", "line 14"], id="duplicate-id"),
    bad(edit(TINY, 1, "0", "7"), 1, 13,
        ["basesegment 7 is not a segmentID of this file"], id="unknown-base"),
    bad(edit(TINY, 21, "2", "5"), 21, 13,
        ["childID 5 is not a segmentID of this file"], id="unknown-child"),
    bad(edit(TINY, 21, "2", "1"), 21, 13,
        ["segment 1 has two parents", "child of segment 0 (line 8)"],
        id="two-parents"),
    bad(edit(HUMANOID, 140, "9", "6"), 140, 18,
        ["segment 6 has two parents", "child of segment 5 (line 133)"],
        id="humanoid-two-parents"),
    bad(edit(HUMANOID, 100, "2", "4"), 100, 19,
        ["the base segment 4 cannot be a child (listed by segment 3)"],
        id="base-as-child"),
    bad(CYCLE, 26, 13, ["cycle of segments: 1 -> 2 -> 1"], id="cycle"),
    bad(edit(CYCLE, 26, "1", "0"), 26, 13,
        ["the base segment 0 cannot be a child (listed by segment 2)"], id="base-as-child-tiny"),
    bad(edit(edit(CYCLE, 14, "2", "1"), 26, "1", "2"), 14, 13,
        ["cycle of segments: 1 -> 1"], id="self-child"),
    bad(delete(TINY, 19, 25), 20, 11,
        ["segment 2 is not connected to the base segment 0"], id="not-connected"),
    # -- semantic: joints
    bad(edit(TINY, 24, "0.0, 0.0", "0.0, 0.0; 0.0, 1.0, 0.0"), 24, 28,
        ["a hinge joint takes exactly 1 jointAxis vector"], id="hinge-two-axes"),
    bad(edit(TINY, 12, "; 0.0, 1.0, 0.0", ""), 12, 28,
        ["a ball-and-socket joint needs 2 jointAxis vectors", "found end of line"],
        id="ball-one-axis"),
    bad(edit(TINY, 25, "0, 90", "0, 90; 0, 10"), 25, 26,
        ["a hinge joint takes exactly 1 jointConstraint pair"], id="hinge-two-pairs"),
    bad(edit(TINY, 13, "; -30, 30", ""), 13, 28,
        ["a ball-and-socket joint needs 2 jointConstraint pairs"], id="ball-one-pair"),
    bad(edit(TINY, 24, "1.0, 0.0, 0.0", "0.0, 0.0, 0.0"), 24, 15,
        ["a jointAxis vector must not have zero length"], id="zero-axis"),
    bad(edit(TINY, 12, "; 0.0, 1.0, 0.0", "; 0.0, 0.0, 0.0"), 12, 30,
        ["a jointAxis vector must not have zero length"], id="zero-second-axis"),
    bad(edit(TINY, 12, "; 0.0, 1.0, 0.0", "; 1.0, 1.0, 0.0"), 12, 30,
        ["two jointAxis vectors must be perpendicular", "45 degrees"],
        id="non-perpendicular"),
    bad(edit(HUMANOID, 63, ";  0.0,", ";  0.0001,"), 63, 38,
        ["must be perpendicular"], id="humanoid-slightly-oblique"),
    bad(edit(TINY, 25, "0, 90", "90, 0"), 25, 21,
        ["lower limit '90' is greater than the upper limit '0'"], id="limits-reversed"),
    bad(edit(HUMANOID, 158, "0, 90", "90, 0"), 158, 24,
        ["lower limit '90' is greater than the upper limit '0'"],
        id="humanoid-knee-reversed"),
    bad(edit(TINY, 13, "-30, 30", "-30, 200"), 13, 35,
        ["jointConstraint value '200' is outside [-180, 180] degrees"],
        id="limit-outside"),
    bad(edit(TINY, 13, "-45, 45; -30, 30", "-100, 100; -90, 30"), 13, 32,
        ["reaches ±90 degrees", "must stay strictly inside ±90", "found '-90'"],
        id="both-ranges-pass-90"),
    # -- size
    bad(TINY, 26, 1, ["too many segments: at most 2"], kwargs={"max_segments": 2},
        id="too-many-segments"),
    # -- segmentMass (kg, beyond the thesis: docs/design.md §2)
    bad(with_mass(TINY, 6, "segmentMass 0.0"), 7, 13,
        ["segmentMass must be positive (kilograms), found '0.0'"], id="zero-mass"),
    bad(with_mass(TINY, 18, "segmentMass -2.5"), 19, 13,
        ["segmentMass must be positive (kilograms), found '-2.5'"], id="negative-mass"),
    bad(with_mass(TINY, 6, "segmentMass heavy"), 7, 13,
        ["expected REAL after 'segmentMass', found 'heavy'"], id="word-for-mass"),
    bad(with_mass(TINY, 6, "segmentMass 1e3"), 7, 13,
        ["expected REAL after 'segmentMass', found '1e3'"], id="exponent-mass"),
    bad(with_mass(TINY, 30, "segmentMass"), 31, 12,
        ["expected REAL after 'segmentMass', found end of line"], id="mass-no-value"),
    bad(with_mass(TINY, 6, "segmentMass 2000000.0"), 7, 13,
        ["number '2000000.0' is out of range"], id="mass-out-of-range"),
    bad(with_mass(TINY, 6, "segmentMass 5.0 kg"), 7, 17,
        ["expected end of line after segmentMass value, found 'kg'"], id="mass-with-unit"),
    bad(with_mass(TINY, 6, "segmentMass 1.0, 2.0"), 7, 16,
        ["expected end of line after segmentMass value, found ','"], id="mass-vector"),
    bad(with_mass(with_mass(TINY, 6, "segmentMass 5.0"), 7, "segmentMass 6.0"), 8, 1,
        ["expected 'segmentChildren', 'segment' or end of file, found 'segmentMass'"],
        id="two-masses"),
    bad(with_mass(TINY, 5, "segmentMass 5.0"), 6, 1,
        ["expected 'segmentPosition', found 'segmentMass'"], id="mass-before-position"),
    bad(with_mass(TINY, 13, "  segmentMass 5.0"), 14, 3,
        ["segmentMass belongs after segmentPosition, before segmentChildren"],
        id="mass-after-children"),
    bad(with_mass(TINY, 6, "segmentmass 5.0"), 7, 1,
        ["expected 'segmentMass', 'segmentChildren', 'segment' or end of file, found 'segmentmass'"],
        id="mass-keyword-case"),
]


@pytest.mark.parametrize(("text", "line", "column", "fragments", "kwargs"), MALFORMED)
def test_malformed(text, line, column, fragments, kwargs):
    with pytest.raises(BodyFileError) as info:
        parse_body(text, "bad.body", **kwargs)
    err = info.value
    assert (err.line, err.column) == (line, column), err.message
    for fragment in fragments:
        assert fragment in err.message
    assert str(err) == f"bad.body:{line}:{column}: {err.message}"


def test_enough_distinct_malformed_cases():
    assert len(MALFORMED) >= 30
    assert len({p.values[0] for p in MALFORMED}) == len(MALFORMED)  # all texts differ


# ---- load_body ---------------------------------------------------------------------------
def test_load_body_errors(tmp_path):
    missing = tmp_path / "missing.body"
    with pytest.raises(BodyFileError) as info:
        load_body(missing)
    assert (info.value.filename, info.value.line, info.value.column) == (str(missing), 1, 1)
    assert "cannot read" in info.value.message

    with pytest.raises(BodyFileError) as info:
        load_body(tmp_path)  # a directory
    assert (info.value.line, info.value.column) == (1, 1)

    bad = tmp_path / "bad.body"
    bad.write_bytes(b"basesegment 0\nsegment\nseg\xc3\xa9ment\xff\n")
    with pytest.raises(BodyFileError) as info:
        load_body(bad)
    assert (info.value.line, info.value.column) == (3, 9)
    assert "not valid UTF-8" in info.value.message and "0xff" in info.value.message

    err = edit(HUMANOID, 43, "4", "4  # waist")
    path = tmp_path / "humanoid.body"
    path.write_text(err, encoding="utf-8")
    with pytest.raises(BodyFileError) as info:
        load_body(path)
    assert str(info.value).startswith(f"{path}:43:21: expected end of line")


def test_load_body_bom(tmp_path):
    path = tmp_path / "bom.body"
    path.write_bytes(b"\xef\xbb\xbf" + TINY.encode())
    body = load_body(path, max_segments=3)
    assert body.name == "bom" and len(body.segments) == 3


# ---- properties --------------------------------------------------------------------------
def parses_or_body_file_error(text: str) -> BodyFileError | None:
    try:
        parse_body(text)
    except BodyFileError as err:
        assert err.line >= 1 and err.column >= 1
        return err
    return None


@settings(max_examples=300, deadline=None)
@given(st.text())
def test_arbitrary_text_only_body_file_errors(text):
    parses_or_body_file_error(text)


KEYWORDS = [
    "basesegment", "segment", "segmentID", "segmentType", "segmentDimension",
    "segmentPosition", "segmentMass", "segmentChildren", "child", "childID", "jointType",
    "jointPosition", "jointAxis", "jointConstraint",
]
NUMBERS = ["0", "1", "2", "4", "-1", "+3", "90", "-90", "180", "200", "0.0", "1.0", "-1.0",
           "0.5", "99999999999", "1e3", ".5", "1.", "nan"]
SOUP = st.lists(
    st.sampled_from(KEYWORDS)
    | st.sampled_from(NUMBERS)
    | st.sampled_from([",", ";", "#", "\n", "\r\n", " ", "\t", ", ", "; "])
    | st.sampled_from(["x", "segmnt", "Segment", "##", "\x00", "é", "\u2028"]),
    max_size=120,
)


@settings(max_examples=300, deadline=None)
@given(SOUP)
def test_token_soup_only_body_file_errors(tokens):
    parses_or_body_file_error(" ".join(tokens))


@st.composite
def mutated_humanoid(draw):
    lines = HUMANOID.split("\n")
    index = draw(st.integers(0, len(lines) - 1))
    action = draw(st.sampled_from(["delete", "duplicate", "replace"]))
    if action == "delete":
        del lines[index]
    elif action == "duplicate":
        lines.insert(index, lines[index])
    else:
        words = lines[index].split()
        junk = draw(st.sampled_from(["x", "1e3", "#", ";", ",", "0", "-5.0", "segment", "7"]))
        if words:
            k = draw(st.integers(0, len(words) - 1))
            words[k] = junk
        lines[index] = "  ".join(words) or junk
    return "\n".join(lines)


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(mutated_humanoid())
def test_mutated_humanoid(text):
    err = parses_or_body_file_error(text)
    if err is not None:
        n_lines = len(text.split("\n"))
        assert 1 <= err.line <= n_lines + 1


# ---- limits and bodies that could not run (every door: CLI, API, GUI) --------------------
def test_a_body_without_joints_is_refused_where_its_base_is_named():
    one = "basesegment 0\nsegment\nsegmentID 0\nsegmentType 0\nsegmentDimension 1, 1, 1\nsegmentPosition 0, 1, 0\n"
    with pytest.raises(BodyFileError) as e:
        parse_body(one, "one.body")
    assert (e.value.line, e.value.column) == (1, 13)
    assert "needs at least one joint" in e.value.message


def test_body_size_limit_in_text_and_files(tmp_path):
    from sim.parser import MAX_BODY_BYTES

    big = TINY + "# " + "x" * MAX_BODY_BYTES + "\n"
    with pytest.raises(BodyFileError) as e:
        parse_body(big, "big.body")
    assert "body file too large" in e.value.message and f"at most {MAX_BODY_BYTES}" in e.value.message
    assert e.value.line == TINY.count("\n") + 1  # where the limit is crossed
    path = tmp_path / "big.body"
    path.write_text(big, encoding="utf-8")
    with pytest.raises(BodyFileError) as e:
        load_body(path)
    assert f"{len(big.encode())} bytes (at most {MAX_BODY_BYTES})" in e.value.message
    assert parse_body(TINY, max_bytes=len(TINY)).dof == 4  # exactly at the limit is fine
