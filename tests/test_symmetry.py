"""Mirror pairs and sign conventions from a body's geometry (sim.symmetry)."""

from __future__ import annotations

import re

from sim.parser import load_body, parse_body
from sim.symmetry import find_symmetry
from support import REPO

HUMANOID_TEXT = (REPO / "bodies" / "humanoid.body").read_text()


def child_pairs(body, sym):
    return {(body.joints[r].child, body.joints[l].child) for r, l in sym.pairs}


def test_the_humanoids_mirror_pairs_and_signs_come_from_its_geometry():
    b = load_body(REPO / "bodies" / "humanoid.body")
    sym = find_symmetry(b)
    # hips, knees, ankles (feet), shoulders, elbows, wrists (hands): right -> left
    assert child_pairs(b, sym) == {(6, 9), (7, 10), (8, 11), (12, 15), (13, 16), (14, 17)}
    assert {b.joints[c].child for c in sym.central} == {0, 1, 2, 3, 5}  # the spine and the pelvis
    assert sym.unpaired == ()
    pairs = {(r, l): s for r, l, s in sym.dof_pairs}
    # walking-notes.md: hip and ankle pitch mirrored (the left first axis is -x), roll alike,
    # yaw mirrored; knees alike; the shoulders' up/down (implicit axis) alike
    assert pairs[(9, 12)] == -1 and pairs[(10, 13)] == 1 and pairs[(11, 14)] == -1  # hips
    assert pairs[(24, 25)] == 1  # knees
    assert pairs[(31, 34)] == -1 and pairs[(32, 35)] == 1 and pairs[(33, 36)] == -1  # ankles
    assert pairs[(19, 22)] == 1  # shoulders up/down
    # on the sagittal plane: pitch symmetric, roll and yaw antisymmetric (waist -> pelvis)
    assert [sym.dof_sign[i] for i in (3, 4, 5)] == [1, -1, -1]
    assert all(sym.dof_partner[i] == i for i in (3, 4, 5))


def test_none_invented_on_a_body_without_left_and_right():
    b = load_body(REPO / "bodies" / "small.body")  # one leg on the plane
    sym = find_symmetry(b)
    assert sym.pairs == () and len(sym.central) == len(b.joints) and sym.unpaired == ()


def test_none_invented_where_the_body_is_asymmetric():
    # the left thigh 0.16 m longer: hip, knee, ankle of the left leg have no mirror image
    text = re.sub(r"(segmentID\s+9\s+segmentType\s+0\s+segmentDimension\s+1\.0,\s+)2\.5(,\s+1\.0\s+"
                  r"segmentPosition\s+0\.0,\s+)2\.6", r"\g<1>2.6\g<2>2.7", HUMANOID_TEXT)
    text = text.replace("jointPosition     -0.1, -2.6, -0.1", "jointPosition     -0.1, -2.7, -0.1")
    assert text != HUMANOID_TEXT
    b = parse_body(text, "long-left-leg")
    sym = find_symmetry(b)
    assert child_pairs(b, sym) == {(12, 15), (13, 16), (14, 17)}  # the arms only
    unpaired = {b.joints[k].child for k in sym.unpaired}
    assert unpaired == {6, 7, 8, 9, 10, 11}
    assert all(sym.dof_partner[i] == -1 for k in sym.unpaired for i in sym.joint_dofs[k])


def test_a_one_armed_body_keeps_its_legs_paired_and_its_arm_unpaired():
    start = HUMANOID_TEXT.index("  child\n    childID       15")
    end = HUMANOID_TEXT.index("# lower chest")
    text = HUMANOID_TEXT[:start] + HUMANOID_TEXT[end:]
    text = text[:text.index("# left upper arm")]  # and the left arm's segments
    b = parse_body(text, "one-arm")
    sym = find_symmetry(b)
    assert child_pairs(b, sym) == {(6, 9), (7, 10), (8, 11)}
    assert {b.joints[k].child for k in sym.unpaired} == {12, 13, 14}


def test_the_sign_convention_follows_the_axes_the_file_gives():
    # give the left hip the right hip's first axis (+x): still mirror images, other signs
    text = HUMANOID_TEXT.replace(
        "    jointPosition -1.2, -0.9, 0.1\n    jointAxis    -1.0, 0.0, 0.0; 0.0, -1.0, 0.0",
        "    jointPosition -1.2, -0.9, 0.1\n    jointAxis    1.0, 0.0, 0.0; 0.0, -1.0, 0.0")
    assert text != HUMANOID_TEXT
    b = parse_body(text, "flipped")
    sym = find_symmetry(b)
    pairs = {(r, l): s for r, l, s in sym.dof_pairs}
    assert pairs[(9, 12)] == 1 and pairs[(10, 13)] == -1 and pairs[(11, 14)] == -1


def test_for_control_a_segment_of_another_shape_keeps_its_joint_mirrored():
    # the right foot 20 % shorter (its extent and its centre): no mirror image of the left foot,
    # but the ankle still sits at the mirror image of the left one, with mirrored axes
    text = re.sub(r"(segmentID\s+8\s+segmentType\s+0\s+segmentDimension\s+0\.7,\s+0\.3,\s+)1\.5", r"\g<1>1.2",
                  HUMANOID_TEXT)
    assert text != HUMANOID_TEXT
    b = parse_body(text, "short-right-foot")
    full = find_symmetry(load_body(REPO / "bodies" / "humanoid.body"))
    assert (6, 9) in child_pairs(b, find_symmetry(b)) and (8, 11) not in child_pairs(b, find_symmetry(b))
    joints = find_symmetry(b, shapes=False)
    assert joints == full  # every pair and sign as on the symmetric humanoid
    # a segment that moves a joint still leaves what hangs from it unpaired (the longer left thigh)
    long_leg = re.sub(r"(segmentID\s+9\s+segmentType\s+0\s+segmentDimension\s+1\.0,\s+)2\.5(,\s+1\.0\s+"
                      r"segmentPosition\s+0\.0,\s+)2\.6", r"\g<1>2.6\g<2>2.7", HUMANOID_TEXT)
    long_leg = long_leg.replace("jointPosition     -0.1, -2.6, -0.1", "jointPosition     -0.1, -2.7, -0.1")
    b = parse_body(long_leg, "long-left-leg")
    assert child_pairs(b, find_symmetry(b, shapes=False)) == {(6, 9), (12, 15), (13, 16), (14, 17)}
