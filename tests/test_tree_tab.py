"""The Tree tab (app/viewer/gui/tree_tab.py) on a real lab and viser GUI, through the tab
interface only (``panel.lab``, ``panel.view``, ``panel.control/shared/guard/say``,
``event.client``): fork from here, download replay, show ancestors."""

from __future__ import annotations

import io
import zipfile
from types import SimpleNamespace

import pytest
import viser

from app.lab import Lab, LabOptions
from app.runs.store import Store
from app.viewer.gui.tree_tab import TreeTab
from support import REPO, free_port, wait_until



class Panel:
    """The tab interface of LabGui, with the view's worker run inline."""

    def __init__(self, lab, view):
        self.lab, self.view, self.said = lab, view, []

    def say(self, text, where=None):
        self.said.append(text)

    def guard(self, fn):
        return fn

    def control(self, fn, slow=False):
        return lambda event: self.say(fn(event))

    def shared(self, handle):
        return handle


class View:
    def __init__(self):
        self.live = self.selected = self.selected_generation = self.opened = None
        self.shown = []

    def submit(self, fn, *args):
        return fn(*args)

    def show_tableau(self, tab):
        self.shown.append(tab)


class Client:
    def __init__(self):
        self.files = []

    def send_file_download(self, name, data, save_immediately=False):
        assert save_immediately  # one click saves the file (no link in a notification to click again)
        self.files.append((name, data))


@pytest.fixture
def setup(tmp_path):
    text = (REPO / "bodies" / "small.body").read_text()
    store = Store(tmp_path)
    lab = Lab(store, LabOptions(body_name="small", body_text=text, preset="smoke", backend="serial",
                                variant="quant-joint", start_paused=True))
    lab.start()
    for n in (1, 2):
        lab.step()
        wait_until(lambda: lab.snapshot().generation == n and lab.snapshot().status == "paused", 60,
                   what=f"generation {n - 1}")
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    view = View()
    panel = Panel(lab, view)
    tab = TreeTab(server.gui, panel)
    yield lab, view, panel, tab
    lab.shutdown()
    server.stop()
    store.close()


def test_fork_from_here_with_and_without_a_seed(setup):
    lab, view, panel, tab = setup
    parent = lab.current_run_id
    tab.generation.value = 0
    tab.seed.value = "x1"
    tab._fork(SimpleNamespace(client=None))
    assert lab.current_run_id == parent  # refused, one line
    tab.seed.value = ""
    msg = tab._fork(SimpleNamespace(client=None))
    assert lab.current_run_id != parent and f"fork of run {parent} at generation 0" in msg and "reproduces" in msg
    tab.seed.value = "5"
    msg = tab._fork(SimpleNamespace(client=None))
    assert "evaluations kept, a fresh generator" in msg
    view.opened = parent  # a browser that opened the parent forks the parent, not the current run
    tab.generation.value = 1
    msg = tab._fork(SimpleNamespace(client=None))
    assert f"fork of run {parent} at generation 1" in msg


def test_download_replay_and_ancestors(setup):
    lab, view, panel, tab = setup
    client = Client()
    tab.generation.value = 1
    tab._download(SimpleNamespace(client=client), False)
    tab.generation.value = 0
    tab._download(SimpleNamespace(client=client), False)  # not kept for generation 0: said, not sent
    tab._download(SimpleNamespace(client=client), True)
    run = lab.current_run_id
    assert [n for n, _ in client.files] == [f"evolab-run{run}-gen1.zip", f"evolab-run{run}-gen0-elite.zip"]
    assert "index.html" in zipfile.ZipFile(io.BytesIO(client.files[0][1])).namelist()
    assert any("cannot export" in s and "(--elite)" in s for s in panel.said)
    tab._ancestors()
    assert "select an individual first" in panel.said[-1] and not view.shown
    view.live, view.selected, view.selected_generation = lab.live(), 1, 1
    tab._ancestors()
    assert view.shown and view.shown[0].kind == "ancestors" and "1-1 of run" in panel.said[-1]
