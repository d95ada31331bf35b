"""*Push it* in the viewer, in process (no browser; :class:`support.FakeClient` tabs): the
Showcase tab's push control re-simulates the selected individual (else the generation's
elite) with the push and shows it in that tab only, the push marked by an arrow at the
pushed base segment, pointing the way it was pushed, drawn around the push time; the tab's
text and the replay's title say what followed. Another tab's view is untouched."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from app.viewer.showcase import MARK_AFTER, MARK_BEFORE
from app.viewer.style import PUSH_COLOR
from support import lab_view, small_lab, wait_until, watching


@pytest.fixture
def lab(tmp_path):
    with small_lab(tmp_path, start=False, seed=7) as lab:
        yield lab


@pytest.fixture
def hub(lab):
    with lab_view(lab) as h:
        yield h


def click(handle):
    """What viser runs for a client's click on a button."""
    for cb in list(handle._impl.update_cb):
        cb(SimpleNamespace(client=None, client_id=None, target=handle))


def push_in(view, direction: str, dv: float, time_s: float) -> str:
    """Set the tab's push controls and press *push it*; the tab's text once it is done."""
    tab = view.gui.showcase
    tab.push_direction.value, tab.push_dv.value, tab.push_time.value = direction, dv, time_s
    click(tab.push_it)
    return wait_until(lambda: view.view == "showcase" and tab.info.content.endswith(" s)") and tab.info.content,
                      120, what="the pushed replay and its message")


def test_push_it_shows_the_marked_push_in_that_tab_only(hub, lab):
    a, b = watching(hub, lab, 1, 2)
    b_tableau, b_info = b.stage.tableau, b.gui.showcase.info.content
    a.select(2)
    text = push_in(a, "left", 1.0, 0.5)
    assert "#2 of generation 0" in text and "pushed 1.0 m/s left at 0.5 s: " in text, text
    assert ("stayed up 2.0 s" in text) != ("fell at " in text), text
    o = a.stage.tableau.info["push"]
    assert o.id == "0-2" and o.direction == "left" and o.text in text
    title = a.stage.tableau.labels[0][0]
    assert title.endswith(o.text) and "#2 of generation 0" in title  # the replay says it in the scene too
    # the marker: an arrow at the base, pointing the way it was pushed (left of the facing), around the push
    m = a.push_marker
    assert m is not None and m.handle is not None and m.handle.name.startswith("/client1/")
    assert tuple(m.handle.colors.reshape(-1, 3)[0]) == PUSH_COLOR
    left = np.array([-o.heading[1], o.heading[0], 0.0])
    tail, tip = m.points[0].astype(float)
    assert (tip - tail) / np.linalg.norm(tip - tail) == pytest.approx(left, abs=1e-5)
    assert m.visible_at(o.time_s) and m.visible_at(o.time_s - MARK_BEFORE + 0.01)
    assert not m.visible_at(0.0) and not m.visible_at(o.time_s + MARK_AFTER + 0.05)
    m.tick(m.t0 + o.time_s + 0.001)  # the frame of the push
    k = round(o.time_s / m.frame_dt)
    assert m.visible and m.handle.visible
    frames = a.stage.tableau.frames[0]
    assert np.asarray(m.handle.position) == pytest.approx(frames[k, 0, :3] + a.stage.tableau.offsets[0], abs=1e-5)
    m.tick(m.t0 + 0.001)  # the episode's start: no arrow yet
    assert not m.visible and not m.handle.visible
    # the other tab: its own view as it was
    assert b.view == "population" and b.stage.tableau is b_tableau and b.push_marker is None
    assert b.gui.showcase.info.content == b_info and "pushed" not in b.gui.showcase.info.content
    # leaving the showcase takes the marker away
    handle = m.handle
    a.back_to_population()
    assert a.push_marker is None and m.handle is None and handle is not None


def test_push_it_without_a_selection_pushes_the_generations_elite_and_says_why_not(hub, lab):
    v = watching(hub, lab)
    text = push_in(v, "back", 0.0, 0.5)
    e = lab.generations(lab.current_run_id)[0].elite_index
    assert f"elite #{e} of generation 0" in text and "pushed 0.0 m/s back at 0.5 s: " in text, text
    assert v.push_marker is not None  # a push of 0 is marked where it would have been
    v.gui.showcase.info.content = ""
    v.gui.showcase.push_time.value = 2.0  # the default time (2 s) is the smoke episode's end: refused
    click(v.gui.showcase.push_it)
    said = wait_until(lambda: v.gui.showcase.info.content.endswith(" s)") and v.gui.showcase.info.content, 60,
                      what="the refusal")
    assert "refused: the push time must be within the episode" in said, said
