"""The ancestors view's builder (app/viewer/ancestors.py) on synthetic replays: rows by
relation, labels naming each member, members without a replay named, not drawn."""

from pathlib import Path

import numpy as np
import pytest

from app.lab import AncestorReplay, Ancestors
from app.viewer.ancestors import ancestors_tableau
from app.viewer.tableaux import rest_pose
from sim.parser import load_body
from sim.settings import PhysicsSettings

SMALL = load_body(Path(__file__).resolve().parent.parent / "bodies" / "small.body")


def member(relation, g, i, frames=5, resimulated=False):
    rest = rest_pose(SMALL, PhysicsSettings())
    fr = None if frames is None else np.repeat(rest[None], frames, axis=0)
    return AncestorReplay(relation, 1, g, i, 0.5 + i, "crossover of 1-0 and 1-2", fr, 0.02, resimulated,
                          None if fr is not None else "not stored")


def test_rows_by_relation_front_to_back_with_labels():
    anc = Ancestors(1, 2, 3, SMALL, PhysicsSettings(), (
        member("selected", 2, 3), member("parent", 1, 0), member("parent", 1, 2, resimulated=True),
        member("grandparent", 0, 1, resimulated=True), member("grandparent", 0, 4, frames=None)))
    tab, line = ancestors_tableau(anc)
    assert tab.kind == "ancestors" and len(tab.frames) == 4  # the one without a replay is not drawn
    x = tab.offsets[:, 0]
    assert x[0] == 0 and x[1] == x[2] < 0 and x[3] < x[1]  # selected in front, parents, then grandparents
    assert tab.offsets[1, 1] != tab.offsets[2, 1]  # the two parents side by side
    texts = [t for t, _ in tab.labels]
    assert texts[0].startswith("selected 2-3: fitness 3.500") and texts[2].startswith("parent 1-2")
    assert "1 selected, 2 parents, 1 grandparent" in line and "0-4 (not stored)" in line and "re-simulated" in line
    assert not np.array_equal(tab.colors[1], tab.colors[2])  # a re-simulated replay is drawn lighter
    lo, hi = tab.bounds
    assert (lo[:2] < tab.offsets.min(axis=0)[:2]).all() and (hi[:2] > tab.offsets.max(axis=0)[:2]).all()


def test_nothing_to_show_is_a_clear_error():
    anc = Ancestors(1, 2, 3, SMALL, PhysicsSettings(), (member("selected", 2, 3, frames=None),))
    with pytest.raises(ValueError, match="no replay of 2-3"):
        ancestors_tableau(anc)
