"""The body editor: a numbered excerpt around the first error with the
line marked and the message beside it, a tall editor, download of the current body file.
The Body tab runs on a real viser GUI with a stand-in for the panel it lives in."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from app.viewer.gui.body_tab import BodyTab, error_excerpt
from sim.errors import BodyFileError
from sim.parser import parse_body
from support import REPO

SMALL = (REPO / "bodies" / "small.body").read_text()


def test_the_excerpt_numbers_the_lines_and_marks_the_error():
    text = "\n".join(f"line {k}" for k in range(1, 21))
    md = error_excerpt(text, 10, 6, "expected a number, found 'x'")
    assert md.startswith("```\n") and md.endswith("\n```")
    rows = md.splitlines()[1:-1]
    assert rows[0] == "   7 | line 7" and rows[-1] == "  13 | line 13"  # three lines either side
    i = rows.index("> 10 | line 10")
    assert rows[i + 1] == "     |      ^ expected a number, found 'x'"  # the caret under column 6
    assert error_excerpt("a\nb", 1, 1, "m").splitlines()[1:3] == ["> 1 | a", "    | ^ m"]  # the pipes line up


class _Panel:
    """What a tab uses of its LabGui: the lab, the view and the control wrappers."""

    def __init__(self, lab):
        self.lab = lab
        self.previews: list = []
        self.view = SimpleNamespace(submit=lambda fn, *a: fn(*a), allowed=lambda: True,
                                    preview=lambda body: self.previews.append(body) or f"preview {body.name}")
        self.said: list[str] = []

    def shared(self, handle):
        return handle

    def gated(self, fn):
        return fn

    def control(self, fn, slow=False):
        return fn

    def guard(self, fn):
        return fn

    def say(self, text, where=None):
        if where is not None:
            where.content = text
        self.said.append(text)


class _Lab:
    def body(self):
        return SimpleNamespace(name="small", text=SMALL)

    def validate_body(self, text, name):
        return parse_body(text, name)

    def physics(self):
        from sim.settings import PhysicsSettings

        return PhysicsSettings()


@pytest.fixture
def tab():
    import viser

    from support import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        yield BodyTab(server.gui, _Panel(_Lab()))
    finally:
        server.stop()


def test_validate_shows_the_numbered_excerpt_beside_the_message(tab):
    broken = SMALL.replace("segmentDimension 0.6, 2.0, 0.6", "segmentDimension 0.6, x, 0.6", 1)
    with pytest.raises(BodyFileError) as err:
        parse_body(broken, "small")
    e = err.value
    tab.text.value = broken
    assert tab._validate() is None
    assert f"{e.line}:{e.column}: {e.message}" in tab.status.content
    assert tab.excerpt.visible and tab.excerpt.content == error_excerpt(broken, e.line, e.column, e.message)
    marked = [r for r in tab.excerpt.content.splitlines() if r.startswith(">")]
    assert len(marked) == 1 and marked[0].split("|")[0].strip() == f"> {e.line}"
    tab.text.value = SMALL
    assert tab._validate() is not None and not tab.excerpt.visible and tab.status.content.startswith("valid:")


def test_the_editor_is_tall_and_the_current_body_downloads(tab):
    sent = []
    client = SimpleNamespace(send_file_download=lambda name, data, **kw: sent.append((name, data)))
    tab.text.value = "edited, not the run's body"
    tab._download(SimpleNamespace(client=client, client_id=1))
    assert sent == [("small.body", SMALL.encode())]  # the current run's body, not the editor's text
    assert "sent small.body" in tab.status.content


def test_a_segment_resized_with_its_sliders_rewrites_the_text_and_the_preview_follows(tab):
    """Choose the small body's segment 1, make it 25 % longer with the length slider: the
    editor's text is resize_segment's (dimension, position and child joints together), it is
    validated and the preview shows the new body; picking
    segment 0 (a click in the preview) moves the sliders to its size."""
    from sim.body_edit import resize_segment, segment_dims

    unit = tab.panel.lab.physics().unit_length
    option = next(o for o in tab.segment.options if o.split(" ", 1)[0] == "1")
    tab.segment.value = option
    tab._show_sizes()
    dims = segment_dims(SMALL)[1]
    assert [h.value for h in tab.sizes] == [round(2 * d * unit, 3) for d in dims]
    width, length, depth = tab.sizes
    length.value = round(2 * dims[1] * unit * 1.25, 3)
    tab._resized(SimpleNamespace(client=None, target=length))
    want = resize_segment(SMALL, 1, (dims[0], length.value / (2 * unit), dims[2]))  # the other axes as written
    assert tab.text.value == want != SMALL
    assert tab.status.content.startswith("valid:")  # the preview validated the new text
    assert tab.panel.previews and tab.panel.previews[-1].source == want
    assert parse_body(want, "small").segment(1).half_extents[1] == pytest.approx(1.25 * dims[1], abs=1e-3)
    tab.pick_segment(0)
    assert tab.segment.value.split(" ", 1)[0] == "0"
    assert [h.value for h in tab.sizes] == [round(2 * d * unit, 3) for d in segment_dims(want)[0]]


def test_a_segment_mass_set_with_its_slider_adds_one_line_and_a_resize_keeps_it(tab):
    """The mass slider starts at the chosen segment's §7.1.1 mass; moved, the text gains that
    segment's one ``segmentMass`` line (set_segment_mass), the preview's body weighs it, and
    a later resize leaves it as written; another segment's mass follows its volume."""
    from sim.body_edit import resize_segment, segment_dims, segment_mass, set_segment_mass
    from sim.world import build_world

    physics = tab.panel.lab.physics()
    tab.pick_segment(1)
    assert tab.mass.value == round(segment_mass(SMALL, 1, physics), 2)
    assert "follows the volume" in tab.size_note.content
    tab.mass.value = 6.4  # as a person's move arrives (viser calls the update callback)
    tab._mass_set(SimpleNamespace(client=None, target=tab.mass))
    want = set_segment_mass(SMALL, 1, 6.4)
    assert tab.text.value == want and len(want.split("\n")) == len(SMALL.split("\n")) + 1
    assert tab.status.content.startswith("valid:") and tab.panel.previews[-1].source == want
    bw = build_world(tab.panel.previews[-1], physics)
    assert bw.body_nodes[bw.body.order.index(1)].getMass() == 6.4
    assert "segmentMass" in tab.size_note.content
    unit = physics.unit_length
    length = tab.sizes[1]
    length.value = round(length.value * 1.2, 3)
    dims = segment_dims(want)[1]
    resized = resize_segment(want, 1, (dims[0], length.value / (2 * unit), dims[2]))
    assert tab.text.value == resized and tab.mass.value == 6.4  # the explicit mass stays
    assert parse_body(resized, "small").segment(1).mass == 6.4
    tab.pick_segment(3)  # the torso: no segmentMass, so its mass grows with its width
    before = tab.mass.value
    assert before == round(segment_mass(resized, 3, physics), 2)
    width = tab.sizes[0]
    width.value = round(width.value * 1.5, 3)
    assert tab.mass.value == round(segment_mass(tab.text.value, 3, physics), 2) > before
    assert "segmentMass" not in tab.text.value.split("# torso", 1)[1]
