"""Resizing a segment in the body file's text (sim/body_edit.py): the numbers that must move
with it move, nothing else in the text changes, and the body stays hung together; setting a
segment's mass adds or rewrites its one ``segmentMass`` line."""

from __future__ import annotations

import numpy as np
import pytest

from sim.body_edit import (explicit_mass, number_text, resize_segment, segment_dims, segment_mass, segment_names,
                           set_segment_mass)
from sim.errors import BodyFileError
from sim.parser import parse_body
from sim.settings import PhysicsSettings
from sim.world import build_world
from support import REPO

HUMANOID = (REPO / "bodies" / "humanoid.body").read_text()
THIGH, SHIN = 6, 7  # the right upper and lower leg of bodies/humanoid.body


def joint_world(body, parent: int, child: int) -> np.ndarray:
    j = next(j for j in body.joints if j.parent == parent and j.child == child)
    return np.add(body.rest_com[parent], j.position)


def test_a_longer_thigh_keeps_its_joints_in_their_places_and_changes_three_kinds_of_number():
    old = parse_body(HUMANOID, "humanoid")
    hx, hy, hz = old.segment(THIGH).half_extents
    text = resize_segment(HUMANOID, THIGH, (hx, 1.2 * hy, hz))
    new = parse_body(text, "humanoid")
    assert new.segment(THIGH).half_extents == pytest.approx((hx, 1.2 * hy, hz))
    parent = next(j.parent for j in old.joints if j.child == THIGH)
    # the hip stays where it was; the hip and the knee are at the same places on the thigh
    # relative to its size
    assert joint_world(new, parent, THIGH) == pytest.approx(joint_world(old, parent, THIGH))

    def on_thigh(body, a, b):
        return (joint_world(body, a, b) - body.rest_com[THIGH]) / body.segment(THIGH).half_extents

    assert on_thigh(new, parent, THIGH) == pytest.approx(on_thigh(old, parent, THIGH))
    assert on_thigh(new, THIGH, SHIN) == pytest.approx(on_thigh(old, THIGH, SHIN))
    # the leg below the knee moved down with it: the body stands taller by the thigh's growth
    grow = 0.2 * abs(joint_world(old, THIGH, SHIN)[1] - joint_world(old, parent, THIGH)[1])
    assert new.standing_height == pytest.approx(old.standing_height + grow)
    # only the thigh's dimension and position and its child joint's position were rewritten
    changed = [(a, b) for a, b in zip(HUMANOID.split("\n"), text.split("\n")) if a != b]
    assert len(text.split("\n")) == len(HUMANOID.split("\n"))
    keywords = sorted(a.split()[0] for a, _ in changed)
    assert keywords == ["jointPosition", "segmentDimension", "segmentPosition"], changed
    assert all(a.split()[0] == b.split()[0] for a, b in changed)


def test_the_base_keeps_its_place_and_only_its_children_move():
    body = parse_body(HUMANOID, "humanoid")
    base = body.base
    hx, hy, hz = body.segment(base).half_extents
    text = resize_segment(HUMANOID, base, (1.5 * hx, hy, hz))
    new = parse_body(text, "humanoid")
    assert new.segment(base).position == body.segment(base).position  # its initial place, not a joint
    assert new.segment(base).half_extents[0] == pytest.approx(1.5 * hx)
    for j_old, j_new in zip(body.joints, new.joints):
        if j_old.parent == base:
            assert j_new.position[0] == pytest.approx(1.5 * j_old.position[0])
            assert j_new.position[1:] == j_old.position[1:]
        else:
            assert j_new.position == j_old.position


def test_the_same_size_is_the_same_text_and_bad_requests_are_refused():
    dims = segment_dims(HUMANOID)
    assert resize_segment(HUMANOID, THIGH, dims[THIGH]) == HUMANOID
    with pytest.raises(ValueError, match="no segment 99"):
        resize_segment(HUMANOID, 99, (1, 1, 1))
    with pytest.raises(ValueError, match="> 0"):
        resize_segment(HUMANOID, THIGH, (1, 0, 1))
    with pytest.raises(BodyFileError):
        resize_segment(HUMANOID.replace("segmentDimension 1.0, 1.0, 1.0", "segmentDimension 1.0, x, 1.0", 1), THIGH,
                       (1, 1, 1))


def test_segments_are_named_by_the_comment_above_them():
    names = segment_names(HUMANOID)
    assert names[0] == "head" and names[THIGH] == "right upper leg" and names[SHIN] == "right lower leg"
    assert len(names) == 18
    assert number_text(1.0) == "1.0" and number_text(0.36) == "0.36" and number_text(-2.75004) == "-2.75"


def changed_lines(old: str, new: str) -> tuple[list[str], list[str]]:
    """The lines only in ``old`` and only in ``new`` (a minimal line diff)."""
    import difflib

    diff = list(difflib.ndiff(old.split("\n"), new.split("\n")))
    return [d[2:] for d in diff if d.startswith("- ")], [d[2:] for d in diff if d.startswith("+ ")]


def test_a_mass_is_one_line_added_after_the_position_then_rewritten_in_place():
    """The thigh's mass from the rule (§7.1.1), then set: one ``segmentMass`` line, after its
    ``segmentPosition`` with the file's value column, and the built body node weighs exactly
    that; set again, only that line's number changes; a resize keeps it."""
    s = PhysicsSettings()
    body = parse_body(HUMANOID, "humanoid")
    assert explicit_mass(HUMANOID, THIGH) is None
    assert segment_mass(HUMANOID, THIGH) == body.segment(THIGH).file_mass * s.mass_scale
    assert segment_mass(HUMANOID, 0) == body.segment(0).file_mass * s.mass_scale * s.head_density  # the head
    text = set_segment_mass(HUMANOID, THIGH, 9.35)
    removed, added = changed_lines(HUMANOID, text)
    assert removed == [] and added == ["segmentMass 9.35"]  # spaced as its segmentPosition line
    lines = text.split("\n")
    at = lines.index("segmentMass 9.35")
    assert lines[at - 1].startswith("segmentPosition 0") and lines[at - 4].split() == ["segmentID", str(THIGH)]
    assert len(lines) == len(HUMANOID.split("\n")) + 1
    assert explicit_mass(text, THIGH) == 9.35 == segment_mass(text, THIGH)
    bw = build_world(parse_body(text, "humanoid"))
    assert bw.body_nodes[bw.body.order.index(THIGH)].getMass() == 9.35
    rule = build_world(body)
    assert bw.total_mass == pytest.approx(rule.total_mass - segment_mass(HUMANOID, THIGH) + 9.35, rel=1e-12)
    again = set_segment_mass(text, THIGH, 12)
    assert changed_lines(text, again) == (["segmentMass 9.35"], ["segmentMass 12.0"])
    assert set_segment_mass(again, THIGH, 12.00001) == again  # the same number as written: no change
    hx, hy, hz = segment_dims(again)[THIGH]
    longer = resize_segment(again, THIGH, (hx, 1.5 * hy, hz))
    assert explicit_mass(longer, THIGH) == 12.0  # an explicit mass stays as written
    assert segment_mass(resize_segment(HUMANOID, THIGH, (hx, 1.5 * hy, hz)), THIGH) > segment_mass(HUMANOID, THIGH)
    head = set_segment_mass(HUMANOID, 0, 4.5)  # "segmentPosition  0.0, ...": the value column kept
    assert changed_lines(HUMANOID, head) == ([], ["segmentMass      4.5"])
    hw = build_world(parse_body(head, "humanoid"))
    assert hw.body_nodes[hw.body.order.index(0)].getMass() == 4.5  # no head density on top


def test_the_mass_line_keeps_the_indentation_and_line_ends_and_bad_masses_are_refused():
    crlf = "basesegment 0\r\nsegment\r\nsegmentID 0\r\nsegmentType 0\r\nsegmentDimension 1.0, 1.0, 1.0\r\n" \
           "  segmentPosition\t0.0, 1.0, 0.0\r\nsegmentChildren\r\nchild\r\nchildID 1\r\njointType 1\r\n" \
           "jointPosition 0.0, 1.0, 0.0\r\njointAxis 1.0, 0.0, 0.0\r\njointConstraint 0, 90\r\nsegment\r\n" \
           "segmentID 1\r\nsegmentType 0\r\nsegmentDimension 0.5, 0.5, 0.5\r\nsegmentPosition 0.0, -0.5, 0.0"
    text = set_segment_mass(crlf, 0, 2.5)
    assert "\r\n  segmentPosition\t0.0, 1.0, 0.0\r\n  segmentMass\t2.5\r\nsegmentChildren\r\n" in text
    last = set_segment_mass(crlf, 1, 0.75)  # the last line, no line end after it
    assert last.endswith("\r\nsegmentPosition 0.0, -0.5, 0.0\r\nsegmentMass 0.75")
    assert parse_body(last, "x").segment(1).mass == 0.75
    with pytest.raises(ValueError, match="no segment 99"):
        set_segment_mass(HUMANOID, 99, 1.0)
    for mass in (0.0, -1.0, 0.00001):
        with pytest.raises(ValueError, match="> 0 kg"):
            set_segment_mass(HUMANOID, THIGH, mass)
    with pytest.raises(BodyFileError):  # a mass out of the parser's bounds
        set_segment_mass(HUMANOID, THIGH, 2e6)
