"""Hostile input in the viewer: with a token, every shared control needs it — a shared
input (the run's settings) changed by a client without the token is refused and reverted,
and the controls that change the run (restart, apply, pause, marks) do nothing for it. Since
every browser tab has its own view (docs/design.md §8), the buttons that change only what
that tab shows (validate, preview, upload, showcase) work without the token and change no
other tab. Non-ASCII tokens work. In process: viser's callbacks are called as viser calls
them for a client's message (the value is already set, then every callback runs)."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import viser

from app.lab import Lab, LabOptions
from app.lab.access import AccessPolicy
from app.runs.store import Store
from app.viewer.view import LabView
from support import REPO, FakeClient, free_port

TOKEN = "geheim-ÄÖÜ-✓"


@pytest.fixture
def view(tmp_path):
    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial"))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub = LabView(server, lab, policy=AccessPolicy.for_bind("127.0.0.1", (1, 2), TOKEN))
    v = hub.connect(FakeClient(server))
    yield v
    lab.shutdown()
    hub.close()
    server.stop()
    store.close()


class Client:
    def __init__(self):
        self.notes = []

    def add_notification(self, title, body, **kw):
        self.notes.append(title)


def client_sets(handle, value, client_id=7):
    """What viser does for a client's GuiUpdateMessage: set the value, then run the callbacks."""
    client = Client()
    handle._impl.value = value
    for cb in list(handle._impl.update_cb):
        cb(SimpleNamespace(client=client, client_id=client_id, target=handle))
    return client


def shared_inputs(v):
    g = v.gui
    return {"seed": (g.run.seed, 99), "preset": (g.run.preset, "thesis" if g.run.preset.value != "thesis" else "smoke"),
            "variant": (g.run.variant, "quant-joint" if g.run.variant.value != "quant-joint" else "sin"),
            "body name": (g.body.name, "evil"), "body text": (g.body.text, "basesegment 0\n")}


def test_shared_inputs_are_reverted_without_the_token(view):
    for name, (handle, new) in shared_inputs(view).items():
        old = handle.value
        assert new != old, name
        client = client_sets(handle, new)
        assert handle.value == old, f"{name} kept a change made without the token"
        assert client.notes == ["token required"], name


def test_shared_inputs_change_with_the_token(view):
    view._token_field = SimpleNamespace(value=TOKEN)  # the client typed it (non-ASCII: compared as bytes)
    for name, (handle, new) in shared_inputs(view).items():
        client = client_sets(handle, new)
        assert handle.value == new and client.notes == [], name
    view._token_field = SimpleNamespace(value="geheim-AOU-?")
    assert not view.allowed()


@pytest.mark.parametrize("button", ["restart", "apply & restart", "pause", "favour", "more like this",
                                    "less like this", "A is better", "same", "breed from picks"])
def test_run_changing_controls_need_the_token(view, button):
    g = view.gui
    s = g.selection
    handle = {"restart": g.run.restart, "apply & restart": g.body.apply, "pause": g.run.pause,
              "favour": s.buttons["favour"], "more like this": s.buttons["more"], "less like this": s.buttons["less"],
              "A is better": s.answers["A"], "same": s.answers["same"], "breed from picks": s.breed}[button]
    lab = view.lab
    before = (lab.current_run_id, lab.snapshot().paused, len(lab.runs()))
    client = client_sets(handle, handle.value)
    view.submit(lambda: None).result(10)  # anything submitted has run
    assert client.notes == ["token required"]
    assert (lab.current_run_id, lab.snapshot().paused, len(lab.runs())) == before


def test_view_only_buttons_work_without_the_token(view):
    """Validate shows its verdict in this tab without the token: it changes no one else's view."""
    g = view.gui
    client = client_sets(g.body.validate, g.body.validate.value)
    assert client.notes == [] and "valid:" in g.body.status.content
