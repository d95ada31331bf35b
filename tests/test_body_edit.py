"""Resizing a segment in the body file's text (sim/body_edit.py): the numbers that must move
with it move, nothing else in the text changes, and the body stays hung together."""

from __future__ import annotations

import numpy as np
import pytest

from sim.body_edit import number_text, resize_segment, segment_dims, segment_names
from sim.errors import BodyFileError
from sim.parser import parse_body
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
