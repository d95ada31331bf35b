"""Issue 10 item 4 in the viewer: with a token, every shared control needs it — a shared
input changed by a client without the token is refused and reverted, and the buttons that
change what every browser sees (validate, preview, upload, open a run, showcase) do nothing
for it. Non-ASCII tokens work. In process: viser's callbacks are called as viser calls
them for a client's message (the value is already set, then every callback runs)."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest
import viser

from app.lab import Lab, LabOptions
from app.lab.access import AccessPolicy
from app.runs.store import Store
from app.viewer.view import LabView
from support import free_port

REPO = Path(__file__).resolve().parent.parent
TOKEN = "geheim-ÄÖÜ-✓"


@pytest.fixture
def view(tmp_path):
    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial"))
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    v = LabView(server, lab, policy=AccessPolicy.for_bind("127.0.0.1", (1, 2), TOKEN))
    yield v
    lab.shutdown()
    v.close()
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
            "body name": (g.body.name, "evil"), "body text": (g.body.text, "basesegment 0\n"),
            "showcase generation": (g.showcase.generation, 3)}


def test_shared_inputs_are_reverted_without_the_token(view):
    for name, (handle, new) in shared_inputs(view).items():
        old = handle.value
        assert new != old, name
        client = client_sets(handle, new)
        assert handle.value == old, f"{name} kept a change made without the token"
        assert client.notes == ["token required"], name


def test_shared_inputs_change_with_the_token(view):
    view._tokens[7] = SimpleNamespace(value=TOKEN)  # the client typed it (non-ASCII: compared as bytes)
    for name, (handle, new) in shared_inputs(view).items():
        client = client_sets(handle, new)
        assert handle.value == new and client.notes == [], name
    view._tokens[7] = SimpleNamespace(value="geheim-AOU-?")
    assert not view.allowed(7)


@pytest.mark.parametrize("button", ["validate", "preview", "upload", "back to the current run", "show elite"])
def test_view_changing_buttons_need_the_token(view, button):
    g = view.gui
    handle = {"validate": g.body.validate, "preview": g.body.preview, "upload": g.body.upload,
              "back to the current run": g.runs.back, "show elite": g.showcase.show_elite}[button]
    status_before, view_before = g.body.status.content, view.view
    client = client_sets(handle, handle.value)
    view.submit(lambda: None).result(10)  # anything submitted has run
    assert client.notes == ["token required"]
    assert g.body.status.content == status_before and view.view == view_before
